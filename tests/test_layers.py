"""The package's layers, read from its import statements (module level and inside functions):
base < core < lab < app, each importing only from its own layer and those below; no module
imports the package's __init__; no import circle of any length; bench's peer workers import
nothing of wbc. The checker is tested on a small made-up package too, so that it can fail."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "wbc"
LAYERS = ("base", "core", "lab", "app")


def modules(root: Path) -> dict[str, Path]:
    """Dotted name -> file, for every module of the package at `root` (the kernel's build sources
    excepted: they are not part of the package)."""
    out = {}
    for f in sorted(root.rglob("*.py")):
        rel = f.relative_to(root.parent).with_suffix("")
        if "kernel" in rel.parts:
            continue
        parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
        out[".".join(parts)] = f
    return out


def imports(name: str, path: Path, known: set[str]) -> set[str]:
    """The package's modules that module `name` imports (absolute or relative, anywhere in it)."""
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    top = name.split(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.split(".")[0] == top}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[:len(package.split(".")) - node.level + 1]
                source = ".".join(base + ([node.module] if node.module else []))
            elif (node.module or "").split(".")[0] == top:
                source = node.module
            else:
                continue
            # `from pkg import sub` imports the submodule; `from mod import name` the module
            subs = {f"{source}.{a.name}" for a in node.names} & (known | {f"{top}._kernel"})
            found |= subs or {source}
    return found - {name}


def layer(name: str) -> int | None:
    parts = name.split(".")
    return LAYERS.index(parts[1]) if len(parts) > 1 and parts[1] in LAYERS else None


def violations(root: Path) -> list[str]:
    """Every upward import, import of the package's __init__, peer import of wbc and import circle."""
    mods = modules(root)
    top = root.name
    graph = {m: imports(m, p, set(mods)) for m, p in mods.items()}
    bad = []
    for m, targets in graph.items():
        if m == top:
            continue   # the package's __init__ is the public API: it may gather from every layer
        for t in sorted(targets):
            if t == top:
                bad.append(f"{m} imports the package's __init__")
            elif ".peers" in m and ".peers" not in t:
                bad.append(f"{m} (a peer worker) imports {t}")
            elif layer(m) is not None and layer(t) is not None and layer(t) > layer(m):
                bad.append(f"{m} ({LAYERS[layer(m)]}) imports {t} ({LAYERS[layer(t)]}): upward")
            elif layer(m) is not None and t.split(".")[1:2] and t != f"{top}._kernel" and layer(t) is None:
                bad.append(f"{m} imports {t}, which is in no layer")
    bad += [f"import circle: {' -> '.join(c)}" for c in circles(graph)]
    return bad


def circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan), each as a sorted list."""
    index, low, stack, on, out, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in graph:
                continue
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_wbc_has_its_four_layers_and_no_module_outside_them():
    mods = modules(PACKAGE)
    assert {m.split(".")[1] for m in mods if m.count(".") >= 1} == {*LAYERS, "_kernel"} - {"_kernel"}
    for name in LAYERS:
        doc = ast.get_docstring(ast.parse((PACKAGE / name / "__init__.py").read_text()))
        assert doc and ("May import" in doc or name == "base"), f"wbc.{name}'s module doc says what it may import"


def test_no_upward_import_no_import_of_the_package_and_no_circle():
    assert violations(PACKAGE) == []


def write(root: Path, files: dict[str, str]) -> Path:
    for rel, text in files.items():
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        (root / rel).write_text(text)
    return root / "wbc"


@pytest.mark.parametrize("files, expected", [
    ({"wbc/core/a.py": "from ..app import b\n", "wbc/app/b.py": ""},
     "wbc.core.a (core) imports wbc.app.b (app): upward"),
    ({"wbc/core/a.py": "def f():\n    from wbc.lab.c import x\n", "wbc/lab/c.py": "x = 1\n"},
     "wbc.core.a (core) imports wbc.lab.c (lab): upward"),
    ({"wbc/lab/a.py": "from .. import __version__\n"}, "wbc.lab.a imports the package's __init__"),
    ({"wbc/core/a.py": "from .b import y\nx = 1\n", "wbc/core/b.py": "def g():\n    from .c import z\n",
      "wbc/core/c.py": "from .a import x\nz = 2\n"}, "import circle: wbc.core.a -> wbc.core.b -> wbc.core.c"),
    ({"wbc/app/peers/w.py": "import wbc.base.errors\n", "wbc/base/errors.py": ""},
     "wbc.app.peers.w (a peer worker) imports wbc.base.errors"),
])
def test_the_checker_finds_each_kind_of_violation(tmp_path, files, expected):
    root = write(tmp_path, {"wbc/__init__.py": "", **{f"wbc/{n}/__init__.py": "" for n in LAYERS}, **files})
    assert expected in violations(root)


def test_the_checker_accepts_downward_and_sideways_imports(tmp_path):
    root = write(tmp_path, {"wbc/__init__.py": "from .app.b import y\n", **{f"wbc/{n}/__init__.py": "" for n in LAYERS},
                            "wbc/base/e.py": "", "wbc/core/a.py": "from ..base import e\nfrom .. import _kernel\n",
                            "wbc/app/b.py": "from ..core.a import x\nfrom . import c\ny = 1\n", "wbc/app/c.py": ""})
    assert violations(root) == []
