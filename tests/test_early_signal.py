"""A Ctrl-C at any moment of a `wbc` command: exit 130 with one line, no traceback (issue 34, E13).

The command line's own imports are light (wbc's package names load on first use, the CLI imports
numpy, Pinocchio, MuJoCo and the kernel only inside a command), so the heavy imports of the first
second run under the signal handlers `main` installs; a KeyboardInterrupt there is the command's.
"""

from __future__ import annotations

import builtins
import subprocess
import sys

import pytest

from wbc.app.cli import main

HEAVY = ("numpy", "pinocchio", "mujoco", "wbc._kernel", "wbc.lab", "wbc.core", "rich", "matplotlib")


def test_the_command_line_imports_nothing_heavy_before_main():
    code = ("import sys, wbc.app.cli; "
            f"print(sorted({{m.split('.')[0] if not m.startswith('wbc') else m for m in sys.modules}} & set({HEAVY!r})))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[]", done.stdout


@pytest.mark.parametrize("module", ["wbc.lab.scenario", "wbc.core.robot", "wbc.lab.sim"])
def test_a_ctrl_c_during_a_commands_first_imports_exits_130_in_one_line(module, monkeypatch, capsys, tmp_path):
    """The signal lands while the command imports `module` (as a Ctrl-C in its first second)."""
    real = builtins.__import__

    def interrupted(name, globals=None, locals=None, fromlist=(), level=0):
        package = (globals or {}).get("__package__") or ""
        full = name if level == 0 else ".".join(package.split(".")[:len(package.split(".")) - level + 1] + [name])
        if full == module or (fromlist and f"{full}.{fromlist[0]}" == module):
            raise KeyboardInterrupt
        return real(name, globals, locals, fromlist, level)

    monkeypatch.setattr(builtins, "__import__", interrupted)
    status = main(["sway", "--duration", "0.1", "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert status == 130 and err == "wbc: interrupted\n", err
