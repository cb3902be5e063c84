"""A refuge in the robot's own room, where every cell behind it is behind a door
(``controllers.arrival.escalation._refuge``, ``Replanner.refuge``).

``doorways:n_robots=20`` at bench seed 7393, episode 2 (episode seed 1549463213): robot_5
and robot_13 stood face to face in one covering cell of a 4 m room, each bound for
another door, for the last 104 s of the episode (348 deadlocks, every one
``unresolved``; 16 of 20 home). Neither had a re-route (the cell holding the other is
the one it stands in) and neither found a refuge: the refuge's candidates come behind
the robot first, and behind each of them lay only cells of other rooms, whose ways go
through a door and are refused, so the ``REFUGE_TRIES`` tries were spent on them and
the free cells of their own room, beside them, were never tried. A way refused by its
route is now refused before any plan is made and is no try.

Then, once the refuge ping-pong's rules met this rule, the same episode brought 18 of 20
home: robot_15, sent to a refuge at 72.9 s, drove towards it past robot_8 (parked for
good at 55.8 s, known to robot_15 since 67.2 s) and stopped 2.8 cm from its body. The
refuge's local controllers had been synthesised without the parked robot (a re-route and
the way home plan around the parked robots the robot knows of, the refuge did not), so
their values, which REG follows and the local search ranks its plans by, led straight at
robot_8; the constraints stopped it at a pose from which no controller of either layer
wins (the fine layer keeps 0.23 m from the body's centre).
Every re-plan from there gave the plan it had (326 ``recover``, each ``unresolved``) and
robot_14 stood behind it. A refuge plan now goes around them too.
"""

from __future__ import annotations

import numpy as np
import pytest

from controllers.abstraction.planner import OfflinePlanner
from controllers.abstraction.store import ControllerCache
from controllers.arrival.escalation import _refuge
from controllers.arrival.fleet import RobotView
from controllers.arrival.layer import ArrivalLayer, goal_target
from controllers.arrival.parking import Body, ParkingMap
from controllers.arrival.passages import PassageKind, find_passages
from controllers.arrival.replan import REFUGE_TRIES
from zonoenv.scenarios.layout import Layout, box, to_scenario

from .test_episodes import NOISE, episode
from .test_liveness import _shared_cache


def hall_and_room():
    """An 8 m hall (eight covering cells) and a 4 m room east of it, one 0.8 m door
    between them. robot_0 stands in the room beside the door, bound for the hall;
    robot_1 stands just east of it, bound for the room's north-east corner."""
    walls = [box(7.9, 8.1, 0.0, 1.6), box(7.9, 8.1, 2.4, 4.0)]
    starts = np.array([(9.0, 3.0, 0.0), (9.55, 2.8, np.pi)], float)
    goals = np.array([(1.0, 1.0), (11.0, 3.4)], float)
    lay = Layout((12.0, 4.0), walls, starts, goals)
    return to_scenario(lay, name="hall_and_room", description="a hall and a room, one door",
                       goal_size=0.6, sensing_radius=1.5, max_time=40.0, zonotopes=12)  # fmt: skip


def _view(planner, name: str, i: int, priority: tuple) -> RobotView:
    pose = np.asarray(planner.scenario.robots[i].start, dtype=np.float64)
    return RobotView(
        name=name, index=i, pose=pose, plan=planner.plan(i), stage=0,
        states=np.tile(pose, (4, 1)), standing=True, stood=True, halted=True, hold=None,
        blockers=(), conflicts=(), local=False, radius=planner.scenario.robots[i].radius,
        margin=float(planner.margin(i)), priority=priority,
    )  # fmt: skip


@pytest.fixture(scope="module")
def layer(tmp_path_factory):
    sc = hall_and_room()
    cache = ControllerCache(tmp_path_factory.mktemp("controllers"))
    planner = OfflinePlanner(sc, cache=cache, progress=False)
    targets = {f"robot_{i}": goal_target(planner.plan(i), r.goal) for i, r in enumerate(sc.robots)}
    passages = find_passages(sc.bounds, sc.obstacle_union)
    return ArrivalLayer(planner, targets, passages, ParkingMap(planner.grid, {}))


def test_the_map_puts_more_cells_behind_the_door_than_a_refuge_tries(layer):
    (door,) = layer.passages
    assert door.kind is PassageKind.DOOR
    m = layer.planner.scenario.robots[0].start
    o = layer.planner.scenario.robots[1].start
    c = layer.planner.covering.centers[:, :2]
    behind = (c - m[:2]) @ (np.asarray(o[:2]) - m[:2]) <= 0.0
    hall = c[:, 0] < 8.0
    assert (behind & hall).sum() > REFUGE_TRIES  # every one behind the door
    own = np.linalg.norm(c - m[:2], axis=1) < 0.5  # the cell it stands in
    assert not (behind & ~hall & ~own).any()  # the room's others are beside it or in front


def test_a_refuge_is_found_in_the_room_past_the_cells_behind_the_door(layer):
    planner = layer.planner
    m = _view(planner, "robot_0", 0, (0, 0, 0))
    o = _view(planner, "robot_1", 1, (0, 0, 1))
    got = _refuge(layer, m, [o], {})
    assert got is not None  # before: the six tries went to the hall, all refused
    centre = np.asarray(got.region.polygon.centroid.coords[0])
    assert centre[0] > 8.1  # in the room
    assert layer.traversals.first(got.plan.route) is None  # through no door
    # off the other robot's route and off the cells that hold it
    assert got.plan.route.cells[-1] not in set(o.plan.route.cells)


def test_a_refuge_plan_goes_around_a_parked_robot_the_refugee_knows_of(layer):
    """A robot parked for good on the way to the refuge found above: the refuge's local
    controllers plan around it (no stage wins at any pose beside its body), as a
    re-route and the way home do. Without it, in the doorways episode below, the refuge
    plan drove robot_15 to 2.8 cm of parked robot_8, where no controller of either layer
    wins, and it stood there for the rest of the episode."""
    planner = layer.planner
    m = _view(planner, "robot_0", 0, (0, 0, 0))
    o = _view(planner, "robot_1", 1, (0, 0, 1))
    blind = _refuge(layer, m, [o], {})
    centre = np.asarray(blind.region.polygon.centroid.coords[0])
    body = Body(float(centre[0]), float(centre[1]), 0.1)  # parked in that refuge
    got = _refuge(layer, m, [o], {}, parked={"robot_9": body}, known={"robot_0": {"robot_9"}})
    assert got is not None
    near = m.radius + body.radius  # poses touching the parked body, every heading
    th = np.linspace(-np.pi, np.pi, 16, endpoint=False)
    ring = [(body.x + r * np.cos(a), body.y + r * np.sin(a), h)
            for r in (0.0, near / 2, near) for a in th for h in th]  # fmt: skip
    # the blind plan wins beside the body (its refuge square is there); the plan that
    # knows of the body wins nowhere it touches
    assert any((st.controller.values_at(ring) >= 0).any() for st in blind.plan.stages)
    assert not any((st.controller.values_at(ring) >= 0).any() for st in got.plan.stages)
    # and a robot that knows of no parked robot gets the refuge it got before
    same = _refuge(layer, m, [o], {}, parked={"robot_9": body}, known={})
    assert same.region.coords == blind.region.coords


@pytest.mark.slow
def test_the_doorways_episode_of_the_room_without_a_refuge_all_arrive():
    """``doorways:n_robots=20``, bench seed 7393, episode 2 (module docstring): 16 of 20
    home before, with 353 ``unresolved``; then 18 of 20 once the refuge ping-pong's rule 4
    met it (robot_15's refuge plan, blind to parked robot_8, drove it to 2.8 cm of it,
    where no controller wins: 326 ``recover``, each ``unresolved``), 20 of 20 with refuge
    plans around the parked robots the refugee knows of."""
    from controllers.evaluation.episodes import resolve_scenario

    sc = resolve_scenario("doorways:n_robots=20", 1549463213)
    rec, steps, policy = episode(sc, _shared_cache(), 1549463213, **NOISE)
    assert all(s >= 0 for s in steps), (steps, policy.outcomes(rec["final"]))
