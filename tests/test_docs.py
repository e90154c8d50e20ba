"""The documentation: Sphinx builds it with warnings as errors, and the tutorial's code runs
verbatim and prints what the tutorial says it prints."""

import re
import subprocess
import sys
from pathlib import Path

DOCS = Path(__file__).parent.parent / "docs"
MARK = "@@wbc-tutorial-block"


def test_sphinx_builds_the_docs_with_warnings_as_errors(tmp_path):
    done = subprocess.run([sys.executable, "-m", "sphinx", "-E", "-W", "--keep-going", "-q", "-b", "html",
                           str(DOCS), str(tmp_path / "html")], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    api = (tmp_path / "html" / "api.html").read_text()
    for name in ("wbc.state.State.integrate", "wbc.controller.Controller.step", "wbc.rig.propose", "wbc.tasks.FrameTask",
                 "wbc.load_run", "wbc.motion.SplineMotion"):
        assert f'id="{name}"' in api, name
    for page in ("index", "tutorial", "method", "adding-a-task"):
        assert (tmp_path / "html" / f"{page}.html").is_file()


def tutorial_blocks() -> list[tuple[str, str]]:
    """(python code, the text block that follows it) for every ```python block of the tutorial."""
    text = (DOCS / "tutorial.md").read_text()
    blocks = re.findall(r"```(\w+)\n(.*?)```", text, flags=re.S)
    pairs = []
    for i, (lang, body) in enumerate(blocks):
        if lang == "python":
            assert i + 1 < len(blocks) and blocks[i + 1][0] == "text", f"python block {len(pairs)} has no output block"
            pairs.append((body, blocks[i + 1][1]))
    return pairs


def test_the_tutorial_runs_verbatim_and_prints_what_it_shows(tmp_path):
    pairs = tutorial_blocks()
    assert len(pairs) >= 6
    script = "".join(f"print({MARK!r}, flush=True)\n{code}" for code, _ in pairs)
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, cwd=tmp_path, timeout=600)
    assert done.returncode == 0, done.stderr
    outputs = done.stdout.split(MARK + "\n")[1:]
    assert len(outputs) == len(pairs)
    for i, ((code, shown), printed) in enumerate(zip(pairs, outputs)):
        assert printed == shown, f"tutorial block {i}:\n{code}\nprinted:\n{printed}\nthe tutorial shows:\n{shown}"
    assert (tmp_path / "stance.png").is_file() and (tmp_path / "hyq.toml").is_file()
