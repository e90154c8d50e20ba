"""The one schema of the user's files (wbc.base.schema): `wbc schema`'s JSON Schemas checked by an
independent validator (jsonschema) against every shipped file and against the bad inputs the
reader refuses; the reader's rules (unknown keys, strict types, ranges, relations) on their own."""

import ast
import copy
import io
import json
import tomllib
from contextlib import redirect_stdout
from dataclasses import dataclass
from pathlib import Path

import jsonschema
import pytest
from hypothesis import example, given, settings, strategies as st

from wbc.app.cli import main
from wbc.base import schema
from wbc.base.errors import InputError
from wbc.base.resources import shipped_dir
from wbc.base.schema import REQUIRED, Invalid, Tables, choice, integer, number, setting, vector

ROOT = Path(__file__).parents[1]


@pytest.fixture(scope="module")
def schemas(tmp_path_factory):
    out = tmp_path_factory.mktemp("schemas")
    buf = io.StringIO()
    with redirect_stdout(buf):
        assert main(["schema", "--out", str(out)]) == 0
    printed = buf.getvalue().split()
    assert printed == [str(out / f"{k}.schema.json") for k in ("scenario", "rig", "sweep")]
    loaded = {k: json.loads((out / f"{k}.schema.json").read_text()) for k in ("scenario", "rig", "sweep")}
    for s in loaded.values():
        jsonschema.Draft202012Validator.check_schema(s)
    return {k: jsonschema.Draft202012Validator(s) for k, s in loaded.items()}


def _errors(validator, data) -> list[str]:
    return [e.message for e in validator.iter_errors(data)]


@pytest.mark.parametrize("kind, folder", [("scenario", "tasks"), ("rig", "robots")])
def test_every_shipped_file_validates_against_its_json_schema(schemas, kind, folder):
    files = sorted(shipped_dir(folder).glob("*.toml"))
    assert len(files) >= 5
    for path in files:
        assert _errors(schemas[kind], tomllib.loads(path.read_text())) == [], path


def test_the_shipped_sweep_validates_against_its_json_schema(schemas):
    files = sorted((ROOT / "examples" / "sweeps").glob("*.toml"))
    assert files
    for path in files:
        assert _errors(schemas["sweep"], tomllib.loads(path.read_text())) == [], path


SCENARIO = tomllib.loads((shipped_dir("tasks") / "sway_horizontal.toml").read_text())
RIG = tomllib.loads((shipped_dir("robots") / "titan8.toml").read_text())


def _edit(data, path, value):
    data = copy.deepcopy(data)
    node = data
    for key in path[:-1]:
        node = node.setdefault(key, {})
    node[path[-1]] = value
    return data


# what the reader refuses and a JSON Schema can state: the independent validator refuses it too
REFUSED = [
    (["timeing"], {"dt": 0.03}), (["timing", "dtt"], 0.03), (["timing", "dt"], 0.0), (["timing", "dt"], "fast"),
    (["timing", "latency_frames"], 11), (["timing", "latency_frames"], 1.5), (["tasks", "vision", "gain"], -10.0),
    (["tasks", "stance", "gain"], 0), (["tasks", "vision", "type"], "image_point"), (["tasks", "vision", "gian"], 1.0),
    (["target", "distance"], 0.0), (["target", "points"], [[0.0, 0.1, 0.2]]), (["motion", "segment"], 0.0),
    (["motion", "radius"], 0.1), (["motion", "type"], "spiral"), (["sensing", "dropout"], 1.5),
    (["sensing", "noise_px"], -1.0), (["sensing", "camera"], "raytraced"), (["faults", "focal_scale"], 0.0),
    (["motion", "pattern"], [1.0, 1e300]), (["tasks", "vision", "cameras"], []), (["tasks", "vision", "points"], []),
    (["numerics", "rank_rtol"], 2.0), (["expect", "stance"], 1.0), (["plant", "velocity_saturation"], 1),
    (["plant", "type"], "bullet"), (["plant", "physics_dt"], 1.0), (["vision", "depth"], "stereo"),
    (["vision", "depth"], -1.0), (["sensing", "frame_period"], 0.0), (["motion"], 3),
    (["estimation"], {"method": "rls", "forgetting": 1e-300}), (["estimation", "method"], "kalman"),
    (["stack", "levels"], []), (["sensing", "dropouts"], [{"start": 1.0}]),
]


@pytest.mark.parametrize("path, value", REFUSED, ids=[".".join(p) + f"={v!r}"[:30] for p, v in REFUSED])
def test_the_json_schema_refuses_what_the_reader_refuses(schemas, path, value, tmp_path):
    from wbc.lab.scenario import scenario_from_data

    data = _edit(SCENARIO, path, value)
    with pytest.raises(InputError):
        scenario_from_data(data, tmp_path / "bad.toml")
    assert _errors(schemas["scenario"], data), (path, value)


def test_the_sweep_json_schema_names_the_solvers_and_plants(schemas):
    base = {"scenario": "sway_horizontal"}
    assert _errors(schemas["sweep"], {**base, "solvers": ["hqp"], "plants": ["mujoco"]}) == []
    assert _errors(schemas["sweep"], {**base, "solvers": ["qp"]}) and _errors(schemas["sweep"], {**base, "plants": []})


def test_a_scenario_that_extends_gives_only_what_it_changes(schemas):
    assert _errors(schemas["scenario"], {"extends": "sway_horizontal", "timing": {"dt": 0.01}}) == []
    assert _errors(schemas["scenario"], {"timing": {"dt": 0.01}})   # without extends: target, motion, stack


@pytest.mark.parametrize("path, value", [(["feet"], "LF_foot"), (["cameras", 0, "position"], [0.0, 0.1]),
                                         (["intrinsics", "fx"], 0.0), (["intrinsics", "fx"], 1e300),
                                         (["neutral", "pose"], "stand"), (["cameras", 0, "fov"], 50)])
def test_the_rig_json_schema_refuses_what_the_rig_reader_refuses(schemas, path, value):
    data = copy.deepcopy(RIG)
    node = data
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    assert _errors(schemas["rig"], data), (path, value)


# -- the reader's rules, on a made-up table --------------------------------------------------------
@dataclass(frozen=True)
class Part:
    """A made-up part."""

    size: float = setting(REQUIRED, number(0.0, 2.0, "m", open_low=True), "its size")


@dataclass(frozen=True)
class Thing:
    """A made-up table."""

    speed: float = setting(1.0, number(0.0, 10.0, "m/s"), "how fast")
    count: int = setting(3, integer(1, 9), "how many")
    frames: int = setting(1, integer(0, 10, "frames"), "how late")
    on: bool = setting(True, bool, "whether")
    kind: str = setting("a", choice("a", "b"), "which")
    where_to: tuple = setting((0.0, 0.0, 1.0), vector(3, 5.0, "m"), "where", key="to")
    parts: tuple = setting((), Tables(Part), "its parts")
    low: float = setting(0.0, number(None, None), "a lower end")
    high: float = setting(1.0, number(None, None), "an upper end")

    def __post_init__(self):
        if not self.low < self.high:
            raise Invalid(self, "high", self.high, f"a number above low ({self.low:g})")


@pytest.mark.parametrize("data, message", [
    ({"sped": 1.0}, "t: unknown key 'sped'; did you mean 'speed'?"),
    ({"speed": 11.0}, "t.speed = 11.0: expected a number in [0, 10] m/s"),
    ({"speed": True}, "t.speed = True: expected a finite number"),
    ({"speed": float("inf")}, "t.speed = inf: expected a finite number"),
    ({"low": float("nan")}, "t.low = nan: expected a finite number"),
    ({"count": 1.5}, "t.count = 1.5: expected an integer"),
    ({"count": 0}, "t.count = 0: expected an integer in 1 .. 9"),
    ({"frames": 11}, "t.frames = 11: expected 0 .. 10 frames"),
    ({"on": 1}, "t.on = 1: expected true or false"),
    ({"kind": "c"}, "t.kind = 'c': expected one of a, b"),
    ({"to": [0, 0]}, "t.to = [0, 0]: expected 3 numbers"),
    ({"to": [0, 0, 9]}, "t.to = [0, 0, 9]: expected numbers in [-5, 5] m"),
    ({"to": "up"}, "t.to = 'up': expected an array of numbers"),
    ({"parts": [{"size": 3.0}]}, "t.parts[0].size = 3.0: expected a number in (0, 2] m"),
    ({"parts": [{}]}, "t.parts[0]: missing key 'size'"),
    ({"parts": {"size": 1.0}}, "t.parts = {'size': 1.0}: expected an array of tables"),
    ({"low": 2.0}, "t.high = 1.0: expected a number above low (2)"),
])
def test_the_reader_names_the_key_the_value_and_what_was_expected(data, message):
    with pytest.raises(InputError) as err:
        schema.read(Thing, data, "t")
    assert str(err.value) == message


def test_the_reader_converts_what_it_accepts():
    t = schema.read(Thing, {"speed": 2, "to": [1, 2, 3], "parts": [{"size": 0.5}]}, "t")
    assert t.speed == 2.0 and isinstance(t.speed, float) and t.where_to == (1.0, 2.0, 3.0)
    assert t.parts == (Part(0.5),) and t.count == 3


def test_a_table_built_from_python_is_checked_by_the_same_schema():
    from wbc.lab.estimation import Estimation
    from wbc.lab.feedforward import FeedForward

    with pytest.raises(InputError, match=r"FeedForward.acceleration_px_s2 = -1.0: expected a number in \(0, "):
        FeedForward(acceleration_px_s2=-1.0)
    with pytest.raises(InputError, match="Estimation.method = 'kalman': expected one of broyden, rls"):
        Estimation(method="kalman")


def test_the_json_schema_of_a_table_states_types_ranges_defaults_and_units():
    s = schema.json_schema(Thing, "thing")
    thing = s["properties"]
    assert thing["speed"] == {"type": "number", "minimum": 0.0, "maximum": 10.0, "default": 1.0,
                              "description": "how fast (m/s)"}
    assert thing["to"]["minItems"] == 3 and thing["to"]["default"] == [0.0, 0.0, 1.0]
    assert thing["kind"]["enum"] == ["a", "b"] and s["additionalProperties"] is False
    assert s["$defs"]["Part"]["required"] == ["size"]
    assert s["$defs"]["Part"]["properties"]["size"]["exclusiveMinimum"] == 0.0


def test_no_module_keeps_its_own_set_of_keys():
    """The keys of every file are the schema's: no *_KEYS set literal anywhere in the product."""
    found = []
    for path in (ROOT / "wbc").rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Assign) and isinstance(node.value, (ast.Set, ast.SetComp)):
                found += [f"{path.name}:{t.id}" for t in node.targets if isinstance(t, ast.Name) and t.id.endswith("KEYS")]
    assert found == []


# -- a fuzz at the parser: a scenario or one clean line, and the JSON Schema never stricter ---------
LEAVES = [(section, key) for section, table in SCENARIO.items() if isinstance(table, dict)
          for key in table if not isinstance(table[key], dict)]
VALUES = st.one_of(st.integers(-5, 5), st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=6),
                   st.booleans(), st.lists(st.floats(-2, 2), max_size=4),
                   st.lists(st.lists(st.floats(-1, 1), min_size=2, max_size=2), max_size=3),
                   st.lists(st.text(max_size=4), max_size=2), st.dictionaries(st.text(max_size=4), st.integers(), max_size=2))


def _near(leaf, factor):
    """The leaf's shipped value scaled by `factor` (a number, or each number of a flat array):
    values that are often valid, so that the accepted branch is exercised too."""
    old = SCENARIO[leaf[0]][leaf[1]]
    if isinstance(old, bool) or isinstance(old, str):
        return old
    if isinstance(old, (int, float)):
        return type(old)(old * factor) if isinstance(old, float) else int(round(old * factor))
    if isinstance(old, list) and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in old):
        return [v * factor for v in old]
    return old


EDITS = st.one_of(st.tuples(st.sampled_from(LEAVES), VALUES),
                  st.builds(lambda leaf, f: (leaf, _near(leaf, f)), st.sampled_from(LEAVES), st.floats(0.0, 3.0)))


@settings(max_examples=400, deadline=None)
@example(edits=[(("timing", "dt"), 0.033)], extra=("tasks", "a\nb", {}))   # found by the fuzzer: a name's newline
@given(edits=st.lists(EDITS, min_size=1, max_size=3),
       extra=st.one_of(st.none(), st.tuples(st.sampled_from(sorted(SCENARIO)), st.text(min_size=1, max_size=5), VALUES)))
def test_fuzzed_scenario_tables_load_or_fail_in_one_line_and_the_json_schema_agrees(schemas, tmp_path_factory, edits,
                                                                                     extra):
    from wbc.lab.scenario import scenario_from_data

    data = copy.deepcopy(SCENARIO)
    for (section, key), value in edits:
        data[section][key] = value
    if extra is not None and isinstance(data[extra[0]], dict):
        data[extra[0]][extra[1]] = extra[2]
    try:
        scenario_from_data(data, Path("fuzz.toml"))
    except InputError as exc:
        assert "\n" not in str(exc)
        return
    assert _errors(schemas["scenario"], data) == [], data   # what the reader takes, an editor takes


def test_every_declared_task_type_is_complete_in_python_and_in_the_json_schema(schemas):
    """What a task type's C++ declaration gives (wbc/kernel/src/task_type.hpp) reaches every place
    it must: a documented Python class whose fields are its parameters (and gain and weight), a
    TOML key for each, the same keys in the scenario's JSON Schema, and set_target's signature
    naming its declared targets."""
    import inspect

    from wbc.core.tasks import FIELD_KINDS, TASK_TYPES

    defs = schemas["scenario"].schema["$defs"]
    for kind, cls in TASK_TYPES.items():
        d = cls.declaration
        params = [p["name"] for p in d["params"]]
        assert d["doc"] and all(p["doc"] for p in d["params"]) and all(p["kind"] in FIELD_KINDS for p in d["params"])
        assert cls.kind == kind and cls.__doc__.startswith(d["doc"])
        keys = set(schema.settings(cls))
        assert keys == set(params) | {"weight"} | ({"gain"} if d["gain"] is not None else set()), kind
        assert set(defs[cls.__name__]["properties"]) == keys | {"type"}, kind
        signature = inspect.signature(cls)
        assert all(name in signature.parameters for name in params), kind
        targets = [p["name"] for p in d["params"] if p["target"]]
        if targets:
            assert list(inspect.signature(cls.set_target).parameters)[1:] == targets, kind
