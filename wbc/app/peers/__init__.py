"""Peer workers for `wbc bench`: each runs inside its own virtual environment (made by
wbc.app.bench, never part of wbc's dependencies) and times a peer solver on the closest problem
to wbc's: solo12 with its 4 feet fixed and a 6-DOF base task (pink_worker, placo_worker), and
the arm reach among collision pairs (arm_*_worker: pink, placo, mink; wbc.app.armbench).

Protocol (stdin/stdout, one JSON line each): the harness sends {"calls": N}; the worker answers
with the per-call times in microseconds; {"run": N} asks an arm worker for a closed loop of N
steps (its times, configurations and failure, if any). {"quit": true} ends it. The first line
from the harness is the setup: {"urdf": text, "q": [...], "feet": [...], "base": name}, or the
arm reach's (wbc.app.armbench.arm_reach).
"""
