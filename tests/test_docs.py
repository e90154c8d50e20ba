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
    for name in ("wbc.core.state.State.integrate", "wbc.core.controller.Controller.step", "wbc.app.rig.propose",
                 "wbc.core.tasks.FrameTask", "wbc.load_run", "wbc.lab.motion.SplineMotion", "wbc.lab.log.RunResult.x"):
        assert f'id="{name}"' in api, name
    for page in ("index", "tutorial", "method", "adding-a-task"):
        assert (tmp_path / "html" / f"{page}.html").is_file()
    check_rendered_api(api)


def _text(html: str) -> str:
    import html as h

    return " ".join(h.unescape(re.sub(r"<[^>]+>", " ", html)).split())


def _section(api: str, anchor: str) -> str:
    """The rendered text of the object with id `anchor`, up to the next object."""
    start = api.index(f'id="{anchor}"')
    nxt = api.find(' id="wbc.', start + 1)
    return _text(api[start:nxt if nxt > 0 else None])


def check_rendered_api(api: str) -> None:
    """What Sphinx renders without a warning but wrongly (issue 21, item 9)."""
    joints = _section(api, "wbc.core.state.State.joints")
    assert "Type:" not in joints and "entries of q from index 7 on" in joints, joints
    form = _section(api, "wbc.core.controller.Controller.form")
    assert "Type:" not in form and '"eq14"' in form.replace("“", '"').replace("”", '"'), form
    run = _section(api, "wbc.lab.sim.run").replace(" ", "")
    assert "stop_reason=None" in run and "lambda" not in run, run
    aids = _section(api, "wbc.lab.aids.ImageAids")
    assert "noise_px ( float ) – the camera’s noise" in aids, aids
    assert "round_pixels ( bool ) – whether the camera gives whole pixels" in aids, aids
    for key in ("peak_ratio", "stance_error_max_m", "active_steps", "error_camera", "verdict"):
        assert key in _section(api, "wbc.lab.log.summarize"), key
    # a module's code block is a block of code, not a paragraph that runs the lines together
    blocks = re.findall(r'<div class="highlight[^"]*"><pre>(.*?)</pre>', api, flags=re.S)
    code = [_text(b).replace(" ", "") for b in blocks]
    assert any(c.startswith("state=State.standing(robot)") for c in code), code[:5]
    assert any(c.startswith("ctl=Controller(robot,stack,HierarchicalQP(),n_points=3)") for c in code)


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


def test_the_readme_is_a_newcomers_page_and_no_page_is_a_history():
    readme = (DOCS.parent / "README.md").read_text()
    assert len(readme.splitlines()) <= 150
    for heading in ("## Quick start", "## The paper's Fig. 4, and ours", "## Where to go next"):
        assert heading in readme
    assert "make sway" in readme and "make test" in readme and "0.0898" in readme
    for page in [DOCS.parent / "README.md", *DOCS.glob("*.md")]:
        assert not re.search(r"\bissues? \d+", page.read_text()), page   # history is in the commits
