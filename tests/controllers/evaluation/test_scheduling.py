"""Running order and affinity groups: larger fleets first, workers keep to their group."""

from __future__ import annotations

from controllers.evaluation import SweepConfig
from controllers.evaluation.scheduling import AffinityQueue, affinity, execution_order

RANDOM = "random:n_robots=3,n_obstacles=2,size=6"


def _specs(scenarios, policies=("p", "q"), episodes=2):
    return SweepConfig(scenarios=scenarios, policies=policies, episodes=episodes).specs()


def test_larger_fleets_run_first_and_the_listed_order_is_kept():
    specs = _specs(("paper", "circle_swap:n=8", "crossing"), policies=("p",))
    order = [s.scenario for s in execution_order(specs)]
    assert order == ["circle_swap:n=8"] * 2 + ["crossing"] * 2 + ["paper"] * 2
    assert specs[0].scenario == "paper"  # reports keep the listed order


def test_seeded_layouts_run_layout_by_layout_with_every_policy():
    specs = _specs((RANDOM, "paper"), episodes=2)
    assert affinity(specs[0]) == (RANDOM, "#", 0)
    assert affinity(specs[-1]) == ("paper", "q")
    order = [(s.scenario, s.policy, s.index) for s in execution_order(specs)]
    assert order[:4] == [(RANDOM, "p", 0), (RANDOM, "q", 0), (RANDOM, "p", 1), (RANDOM, "q", 1)]
    assert order[4:] == [("paper", p, i) for p in ("p", "q") for i in range(2)]
    plain = [(s.policy, s.index) for s in execution_order(specs, by_layout=False)][:4]
    assert plain == [("p", 0), ("p", 1), ("q", 0), ("q", 1)]  # for Ray: listed order


def test_a_worker_keeps_its_group_new_workers_take_free_groups():
    queue = AffinityQueue(_specs(("paper",), episodes=3))
    a, ga = queue.take(None, held=set())
    b, gb = queue.take(None, held={ga})
    assert (ga, gb) == (("paper", "p"), ("paper", "q"))  # not the group A holds
    assert (a.index, b.index) == (0, 0)
    a1, ga1 = queue.take(ga, held={gb})
    assert (a1.policy, a1.index, ga1) == ("p", 1, ga)  # affinity


def test_when_every_group_is_held_a_free_worker_helps_the_largest_from_its_end():
    queue = AffinityQueue(_specs(("paper",), policies=("p",), episodes=4))
    _, group = queue.take(None, held=set())
    spec, helped = queue.take(None, held={group})
    assert helped == group and spec.index == 3  # from the end: the owner goes on from the front
    assert len(queue) == 2
    queue.push_front(spec)  # a retry runs next in its group
    assert queue.take(group, held=set())[0].index == 3
    assert [queue.take(group, set())[0].index for _ in range(2)] == [1, 2]
    assert queue.take(group, set()) is None and len(queue) == 0
