"""Slots of shared goal regions (controllers/arrival/slots.py)."""

from __future__ import annotations

import itertools

import numpy as np

from controllers.arrival.slots import GAP, assign_slots, shared_groups
from zonoenv.scenario import Region


def test_robots_whose_goals_meet_are_grouped_and_others_not():
    goals = [
        Region.box(0, 1, 0, 1),
        Region.box(0.5, 1.5, 0, 1),  # overlaps the first
        Region.box(1.65, 2.0, 0, 1),  # 0.15 from the second: closer than two radii
        Region.box(5, 6, 5, 6),
    ]
    assert shared_groups(goals, [0.1] * 4) == [[0, 1, 2]]


def test_slots_lie_in_each_robots_goal_and_keep_the_robots_apart():
    goal = Region.box(2.0, 3.0, 2.0, 3.0)
    approach = {0: np.array([0.0, 2.5]), 1: np.array([5.0, 2.5]), 2: np.array([2.5, 5.0])}
    slots = assign_slots([0, 1, 2], [goal] * 3, [0.1] * 3, approach)
    assert sorted(slots) == [0, 1, 2]
    for a, b in itertools.combinations(slots.values(), 2):
        assert a.polygon.distance(b.polygon) >= 0.2 + GAP - 1e-9
    for s in slots.values():
        assert goal.polygon.covers(s.polygon)
    # each robot gets the side it comes from
    assert slots[0].bounds[0] == 2.0 and slots[1].bounds[1] == 3.0


def test_no_slots_where_the_region_cannot_keep_them_apart():
    goal = Region.box(0.0, 0.3, 0.0, 0.3)
    assert assign_slots([0, 1], [goal, goal], [0.1, 0.1], {0: np.zeros(2), 1: np.ones(2)}) == {}
