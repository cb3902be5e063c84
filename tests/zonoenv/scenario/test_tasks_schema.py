"""``[[regions]]`` and robot ``task`` in the scenario schema: reading, writing, validation."""

from __future__ import annotations

import pytest

import zonoenv.scenario as S
from zonoenv.errors import ScenarioError

BASE = """
name = "t"
tau = 0.3
max_time = 60.0
sensing_radius = 1.5

[workspace]
bounds = [[0.0, 8.0], [0.0, 6.0]]

[[obstacles]]
box = [3.5, 4.5, 0.0, 3.0]

[[regions]]
name = "pickup"
box = [0.5, 1.5, 4.5, 5.5]

[[regions]]
name = "dropoff"
box = [6.5, 7.5, 0.5, 1.5]

[[regions]]
name = "hazard"
polygon = [[5.0, 3.0], [6.0, 3.0], [5.5, 4.0]]

[[robots]]
start = [1.0, 1.0, 0.0]
task = "F(pickup & F dropoff) & G !hazard"

[[robots]]
start = [7.0, 5.0, 0.0]
goal = { box = [0.5, 1.5, 0.5, 1.5] }
"""
TASK = "F(pickup & F dropoff) & G !hazard"


def _with(task: str = TASK, extra: str = "", replace: tuple[str, str] | None = None) -> str:
    text = BASE.replace(TASK, task) + extra
    if replace is not None:
        text = text.replace(*replace)
    return text


def test_round_trip_keeps_regions_and_tasks():
    s = S.loads(BASE)
    assert [r.name for r in s.regions] == ["pickup", "dropoff", "hazard"]
    assert s.robots[0].task == TASK and s.robots[0].goal is None
    assert s.robots[1].task is None and s.robots[1].goal is not None
    assert s.has_tasks
    again = S.loads(S.dumps(s))
    assert again == s
    assert again.fingerprint() == s.fingerprint()


def test_a_task_changes_the_fingerprint():
    s = S.loads(BASE)
    t = S.loads(_with("F(dropoff & F pickup) & G !hazard"))
    assert s.fingerprint() != t.fingerprint()


@pytest.mark.parametrize(
    ("text", "field", "reason"),
    [
        (_with("F(pickup & F dropof)"), "robots[0].task", "unknown regions ['dropof']"),
        (_with("F(pickup &"), "robots[0].task", "not a valid LTLf formula"),
        (_with("F pickup & G !pickup"), "robots[0].task", "is unsatisfiable"),
        (_with("F Pickup"), "robots[0].task", "not a valid LTLf formula"),
        (
            _with("F(pickup) & X(hazard & dropoff)"),
            "robots[0].task",
            "no path of the free space at the robot's radius 0.1 m",
        ),
        (_with(replace=('name = "hazard"', 'name = "lastmile"')), "regions[2].name", "may not"),
        (_with(replace=('name = "hazard"', 'name = "Hazard"')), "regions[2].name", "lowercase"),
        (_with(replace=('name = "hazard"', 'name = "pickup"')), "regions[2].name", "repeats"),
        (
            _with(replace=("box = [6.5, 7.5, 0.5, 1.5]", "box = [3.6, 4.4, 0.5, 1.5]")),
            "regions[1]",
            "lies inside the obstacles",
        ),
        (
            _with(replace=("box = [6.5, 7.5, 0.5, 1.5]", "box = [6.5, 8.5, 0.5, 1.5]")),
            "regions[1].box",
            "outside the workspace",
        ),
    ],
)
def test_bad_tasks_and_regions_name_the_field(text, field, reason):
    with pytest.raises(ScenarioError) as err:
        S.loads(text)
    assert err.value.field == field
    assert reason in str(err.value)


def test_unrealisable_task_names_the_failing_conjunct():
    # the dropoff walled in: F(pickup & F dropoff) fails alone, G !hazard does not
    walls = """
[[obstacles]]
box = [6.0, 8.0, 1.8, 2.2]

[[obstacles]]
box = [6.0, 6.2, 0.0, 2.2]
"""
    with pytest.raises(ScenarioError, match=r"subformula 'F\(\(pickup & F\(dropoff\)\)\)'"):
        S.loads(_with(extra=walls))


def test_a_robot_needs_exactly_one_of_goal_and_task():
    both = BASE.replace(
        'task = "F(pickup & F dropoff) & G !hazard"',
        'task = "F pickup"\ngoal = { box = [0.5, 1.5, 0.5, 1.5] }',
    )
    with pytest.raises(ScenarioError, match="exactly one of 'goal'"):
        S.loads(both)
    neither = BASE.replace('task = "F(pickup & F dropoff) & G !hazard"', "")
    with pytest.raises(ScenarioError, match=r"robots\[0\]\.goal: missing required key"):
        S.loads(neither)
    s = S.loads(BASE)
    with pytest.raises(ScenarioError, match="exactly one of goal or task"):
        s.replace(robots=(s.robots[0].__class__(start=(1.0, 1.0, 0.0)), s.robots[1]))


def test_regions_table_rejects_unknown_keys():
    with pytest.raises(ScenarioError, match="unknown key"):
        S.loads(BASE.replace('name = "pickup"', 'name = "pickup"\ncolour = "red"'))
