"""Peer workers for `wbc bench`: each runs inside its own virtual environment (made by
wbc.app.bench, never part of wbc's dependencies) and times a peer solver on the closest problem
to wbc's: solo12 with its 4 feet fixed and a 6-DOF base task.

Protocol (stdin/stdout, one JSON line each): the harness sends {"calls": N}; the worker answers
with the per-call times in microseconds. {"quit": true} ends it. The first line from the
harness is the setup: {"urdf": text, "q": [...], "feet": [...], "base": name}.
"""
