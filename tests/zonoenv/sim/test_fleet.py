"""Fleet: an episode of the simulator without the PettingZoo layer (exact flow, contacts)."""

from __future__ import annotations

import numpy as np
import pytest

from zonoenv import dynamics
from zonoenv.scenario import Region, RobotSpec, Scenario
from zonoenv.sim.collision import CollisionWorld
from zonoenv.sim.contacts import BOUNDARY, TOL
from zonoenv.sim.fleet import Fleet
from zonoenv.sim.rewards import step_params
from zonoenv.sim.state import FleetLayout


def _fleet() -> Fleet:
    s = Scenario(
        name="fleet",
        tau=0.5,
        max_time=20.0,
        sensing_radius=1.0,
        bounds=((0.0, 4.0), (0.0, 4.0)),
        robots=(
            RobotSpec(start=(1.0, 1.0, 0.0), goal=Region.box(3, 3.5, 3, 3.5)),
            RobotSpec(start=(3.5, 2.0, 0.0), goal=Region.box(0.5, 1, 0.5, 1), start_time=1.0),
        ),
    )
    world = CollisionWorld(s)
    world.reset()
    fleet = Fleet(FleetLayout.build(s, world), world)
    fleet.start(fleet.layout.nominal_starts.copy(), fleet.layout.nominal_start_times.copy(),
                step_params(0.5, TOL, 1.0, 0.01, 10.0))  # fmt: skip
    return fleet


def test_live_robots_follow_the_exact_flow_and_late_ones_wait():
    fleet = _fleet()
    u = np.array([[0.8, 0.6], [1.0, 0.0]])
    out = fleet.step(u, terminate=True, collision_penalty=10.0, goal_reward=10.0)
    expected = dynamics.flow(np.array([1.0, 1.0, 0.0]), u[0], 0.5)
    assert fleet.state.poses[0] == pytest.approx(expected, abs=1e-12)
    assert fleet.state.poses[1].tolist() == [3.5, 2.0, 0.0]  # starts at t = 1 s
    assert out.reward[1] == 0.0 and not out.terminated.any() and fleet.step_count == 1
    assert fleet.state.dist[0, 1] == pytest.approx(np.hypot(*(fleet.state.poses[0, :2] - [3.5, 2])))
    with pytest.raises(ValueError):  # poses are read-only: a step makes new ones
        fleet.state.poses[0, 0] = 0.0


def test_a_wall_contact_stops_and_ends_the_robot():
    fleet = _fleet()
    u = np.array([[0.0, 0.0], [0.0, 0.0]])
    fleet.step(u, terminate=True, collision_penalty=10.0, goal_reward=10.0)
    fleet.step(u, terminate=True, collision_penalty=10.0, goal_reward=10.0)  # robot 1 starts
    out = fleet.step(
        np.array([[0.0, 0.0], [1.0, 0.0]]), terminate=True, collision_penalty=10.0, goal_reward=10.0
    )
    (event,) = out.events
    assert event[:2] == (1, BOUNDARY) and 1.0 < event[2] < 1.5
    assert fleet.state.poses[1, 0] + 0.1 == pytest.approx(4.0, abs=1e-8)  # stopped at the wall
    assert out.terminated.tolist() == [False, True] and fleet.collided.tolist() == [False, True]
