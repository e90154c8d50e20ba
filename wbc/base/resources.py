"""Where the shipped robots/, tasks/ and viz/ folders are.

In the source tree they sit at the top of the repository, beside wbc/; in an installed wheel
they are wbc/robots, wbc/tasks and wbc/viz (pyproject.toml maps them in as package data).
"""

from __future__ import annotations

from pathlib import Path

_PACKAGE = Path(__file__).resolve().parents[1]   # wbc/, this file being wbc/base/resources.py


def shipped_dir(kind: str) -> Path:
    """The folder of shipped files of `kind` ('robots', 'tasks' or 'viz')."""
    for candidate in (_PACKAGE / kind, _PACKAGE.parent / kind):
        if candidate.is_dir():
            return candidate
    raise FileNotFoundError(f"wbc installation is incomplete: no '{kind}' folder beside {_PACKAGE}")
