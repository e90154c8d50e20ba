"""The Makefile's set-up is keyed on contents: a checkout that changes no file's content
rebuilds nothing, an edited kernel source (any file under wbc/kernel, tasks/*.cpp included)
rebuilds the kernel alone, an edited pyproject.toml sets everything up again. Run on a copy
of the Makefile and the files it hashes, with a stand-in python that does nothing."""

import os
import shutil
import subprocess
from pathlib import Path

ROOT = Path(__file__).parent.parent


def make(tree: Path, fake: Path, dry: bool = True) -> str:
    args = ["make", "-C", str(tree), *(["-n"] if dry else []), "test", f"BIN={fake}", f"PY={fake}/python"]
    done = subprocess.run(args, capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    return done.stdout


def test_the_set_up_is_rebuilt_by_content_not_by_file_times(tmp_path):
    tree = tmp_path / "repo"
    (tree / "wbc").mkdir(parents=True)
    shutil.copy(ROOT / "Makefile", tree)
    shutil.copy(ROOT / "pyproject.toml", tree)
    shutil.copytree(ROOT / "wbc" / "kernel", tree / "wbc" / "kernel")
    (tree / ".venv").mkdir()                             # what `python -m venv` would make
    fake = tmp_path / "bin"
    fake.mkdir()
    (fake / "python").write_text("#!/bin/sh\nexit 0\n")
    (fake / "python").chmod(0o755)
    full, kernel_only = "-e '.[test]'", "--no-deps -e ."

    assert full in make(tree, fake)                      # a fresh checkout: the whole set-up
    make(tree, fake, dry=False)
    assert "pip install" not in make(tree, fake)         # set up: nothing to do
    for path in tree.rglob("*"):                         # a checkout that touches every file
        os.utime(path)
    assert "pip install" not in make(tree, fake)
    posture = tree / "wbc" / "kernel" / "src" / "tasks" / "posture.cpp"
    posture.write_text(posture.read_text() + "\n// edited\n")
    plan = make(tree, fake)
    assert kernel_only in plan and full not in plan      # the kernel alone
    make(tree, fake, dry=False)
    assert "pip install" not in make(tree, fake)
    (tree / "pyproject.toml").write_text((tree / "pyproject.toml").read_text() + "\n# edited\n")
    assert full in make(tree, fake)
