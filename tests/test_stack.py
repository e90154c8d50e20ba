"""Stacks: the math of tasks in Python, the same stack from TOML, printing and bad TOML."""

import pytest

from conftest import robot
from wbc.base import schema
from wbc.core.stack_toml import TASKS, StackTable
from wbc.base.errors import InputError
from wbc.lab.scenario import load_scenario
from wbc.core.stack_toml import stack_from_toml
from wbc.core.task import Level, Stack
from wbc.core.tasks import ImagePoints, JointVelocityLimits, Regularization, StanceDistances


def shape(stack):
    return [[(type(t).__name__, t.name, t.gain, t.weight) for t in lvl.tasks] for lvl in stack.levels]


def test_operators_build_levels_in_priority_order():
    stance, vision, reg = StanceDistances(name="stance"), ImagePoints(name="vision"), Regularization(name="reg")
    limits = JointVelocityLimits(name="vmax")
    stack = (stance / (vision + 0.1 * reg)) << limits
    assert isinstance(stack, Stack) and len(stack) == 3
    assert shape(stack) == [[("JointVelocityLimits", "vmax", 1.0, 1.0)],
                            [("StanceDistances", "stance", 5.0, 1.0)],
                            [("ImagePoints", "vision", 10.0, 1.0), ("Regularization", "reg", 1.0, 0.1)]]
    assert reg.weight == 1.0  # weighting returns a weighted copy
    assert isinstance(vision + reg, Level)
    assert shape(stance / vision / reg) == shape(Stack([stance, vision, reg]))


def test_the_default_scenario_stack_is_the_papers_written_in_toml():
    sc = load_scenario()
    python = StanceDistances(name="stance", gain=5.0, rank_rtol=1e-3) / ImagePoints(name="vision", gain=10.0) \
        / Regularization(name="smallest_feet_motion", space="feet")
    assert shape(sc.stack) == shape(python)
    assert sc.stack.levels[0].tasks[0].rank_rtol == 1e-3


def test_printing_a_stack_shows_levels_tasks_and_row_counts():
    text = load_scenario("sway_limits").stack.describe(robot("titan8"), 12)
    assert "Stack of 4 level(s)" in text
    assert "level 0: joint_limits (joint_position_limits) + velocity_limits (joint_velocity_limits)" in text
    assert "stance: 6 equality rows, 0 inequality rows" in text
    assert "field_of_view: 0 equality rows, 24 inequality rows" in text
    assert "velocity_limits: 0 equality rows, 24 inequality rows" in text
    assert "balance: 0 equality rows, 4 inequality rows" in text
    hexa = load_scenario().stack.describe(robot("hexapod"), 12)
    assert "stance: 15 equality rows" in hexa


def _stack(levels, tasks, constraints=None):
    data = {"levels": levels} | ({"constraints": constraints} if constraints is not None else {})
    return stack_from_toml(schema.read(StackTable, data, "t.stack"), schema.value({"schema": TASKS}, tasks, "t.tasks"),
                           "t.stack")


def test_toml_weights_and_constraints():
    st = _stack([["a", {"task": "b", "weight": 0.25}]],
                {"a": {"type": "image_points"}, "b": {"type": "regularization", "space": "joints"},
                 "v": {"type": "joint_velocity_limits", "limit": 0.3}}, ["v"])
    assert shape(st) == [[("JointVelocityLimits", "v", 1.0, 1.0)],
                         [("ImagePoints", "a", 10.0, 1.0), ("Regularization", "b", 1.0, 0.25)]]
    assert st.levels[0].tasks[0].limit == 0.3


@pytest.mark.parametrize("levels, tasks, message", [
    ([["a"]], {"a": {"type": "image_point"}}, "unknown task type; did you mean 'image_points'?"),
    ([["vison"]], {"vision": {"type": "image_points"}}, "no task named 'vison'; did you mean 'vision'?"),
    ([], {}, "expected a non-empty array of levels"),
    ([[]], {"a": {"type": "image_points"}}, "levels[0] is empty"),
    ([["a"]], {"a": {"type": "image_points", "gian": 3.0}}, "unknown key 'gian'; did you mean 'gain'?"),
    ([["a"]], {"a": {"type": "image_points", "gain": -3.0}}, "gain = -3.0: expected a number in (0, 10000] 1/s"),
    ([["a"]], {"a": {"type": "regularization", "space": "hands"}}, "space = 'hands': expected one of feet, joints"),
    ([["a"]], {"a": {"type": "image_points", "points": ["one"]}}, "expected an array of point indices"),
    ([["a"]], {"a": "image_points"}, "expected a table with a 'type'"),
])
def test_bad_toml_stacks_are_one_line_errors(levels, tasks, message):
    with pytest.raises(InputError) as info:
        _stack(levels, tasks)
    assert message in str(info.value) and "\n" not in str(info.value)


def test_stack_builders_insert_add_and_remove_tasks():
    stance, vision = StanceDistances(name="stance"), ImagePoints(name="vision")
    reg, vmax = Regularization(name="reg"), JointVelocityLimits(name="vmax", limit=1.0)
    base = stance / vision
    assert [lvl.name() for lvl in base.with_level(reg).levels][-1] == reg.describe()
    assert base.with_constraints(vmax).levels[0].tasks == (vmax,)
    assert [t.name for t in base.with_level(reg, at=1).levels[1].tasks] == ["reg"]
    assert [t.name for t in base.with_task(reg, 1).levels[1].tasks] == ["vision", "reg"]
    assert [t.name for t in base.with_task(reg, 1).without("vision").tasks] == ["stance", "reg"]
    assert len(base.without("vision")) == 1 and len(base) == 2   # copies: the original is kept
    with pytest.raises(InputError, match="no task named 'visoin'; did you mean 'vision'"):
        base.without("visoin")
    with pytest.raises(InputError, match="level 2: expected a level index in 0 .. 1"):
        base.with_task(reg, 2)
    with pytest.raises(InputError, match=r"with_dt: dt = 0: expected a number in \[1e-05, 1\] s"):
        load_scenario().with_dt(0)
    assert load_scenario().with_dt(0.01).steps == 1400   # 14 s
