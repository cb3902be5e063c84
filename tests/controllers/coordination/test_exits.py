"""Clear exits (controllers/coordination/exits.py): a robot waiting for a grant in front
of a mouth leaves it while a granted robot is to come out there."""

from __future__ import annotations

import os
from types import SimpleNamespace

import numpy as np
import pytest

import zonoenv
from controllers import AbstractionController, run_episode
from controllers.abstraction.store import ControllerCache
from controllers.coordination.exits import CLEAR_RADIUS, coming_out, exit_clearers
from controllers.coordination.messages import EventLog
from controllers.coordination.passages import Claim, PassageBoard, passage_mouths
from controllers.coordination.reservations import narrow_passages
from controllers.evaluation.episodes import resolve_scenario
from zonoenv.scenario import load

from .oracle import find_contacts


@pytest.fixture(scope="module")
def junction():
    """The X junction of ``junction:n_robots=10`` as a board: one cross-shaped passage
    with its four mouths (the mouth indices: nearest first to the south, west, north, east
    arm ends, as sorted below)."""
    sc = load("junction:n_robots=10,seed=0")
    zones = narrow_passages(sc.bounds, sc.obstacle_union)
    mouths = passage_mouths(zones, sc.bounds, sc.obstacle_union)
    centres = np.zeros((1, 2))
    board = PassageBoard(zones, mouths, centres, EventLog(), reach=sc.sensing_radius)
    return sc, board


def _mouth(board, where: str) -> int:
    m = board.mouths[0]
    c = m.mean(axis=0)
    d = {"south": (0, -1), "west": (-1, 0), "north": (0, 1), "east": (1, 0)}[where]
    return int(np.argmax((m - c) @ np.array(d, dtype=float)))


def _agent(x: float, y: float, held: int = 5) -> SimpleNamespace:
    return SimpleNamespace(pose=np.array([x, y, 0.0]), held=held)


def _table(board, claims: dict[str, Claim]) -> None:
    for name in claims:
        board.tables[name] = dict(claims)


def test_a_robot_waiting_before_a_junction_mouth_clears_it_for_one_coming_out(junction):
    """Robots wait 1.5 m west of the west mouth (outside its 1 m apron, where the old
    rule, apron and corridors only, left them standing in the way) while a robot inside
    the crossing, out of their sensing range, is granted to come out there: both are
    asked to leave; one 2.5 m away, one waiting for another mouth, one not holding and
    the one coming out are not."""
    _, board = junction
    west, east, north = (_mouth(board, s) for s in ("west", "east", "north"))
    mx, my = board.mouths[0][west]
    far_x, far_y = board.mouths[0][north]
    claims = {
        "out": Claim("out", 0, 10, 0, east, west, 1, "inside"),  # east -> west, inside
        "a": Claim("a", 1, 10, 0, west, east, 2, "request"),
        "b": Claim("b", 2, 10, 0, west, north, 3, "request"),
        "far": Claim("far", 3, 10, 0, west, north, 4, "request"),
        "idle": Claim("idle", 4, 10, 0, west, north, 5, "request"),
        "other": Claim("other", 5, 10, 0, north, east, 6, "request"),
    }
    _table(board, claims)
    agents = {
        "out": _agent(mx + 3.0, my, held=0),  # in the crossing, 3 m from the mouth
        "a": _agent(mx - 1.5, my),
        "b": _agent(mx - 1.2, my + 0.8),
        "far": _agent(mx - 2.5, my),
        "idle": _agent(mx - 1.0, my - 0.5, held=0),
        "other": _agent(far_x, far_y + 1.0),
    }
    live = list(agents)
    assert not board.in_apron(0, agents["a"].pose)  # the old rule's area
    got = exit_clearers(board, agents, live)
    assert got == [("a", "out"), ("b", "out")]
    assert all(np.hypot(*(agents[n].pose[:2] - (mx, my))) <= CLEAR_RADIUS for n, _ in got)
    assert exit_clearers(board, agents, live, skip={"a"}) == [("b", "out")]  # in a refuge
    # nobody comes out at the west mouth: nobody moves
    _table(board, {**claims, "out": Claim("out", 0, 11, 0, west, east, 1, "inside")})
    assert exit_clearers(board, agents, live) == []


def test_the_robot_inside_is_named_before_one_granted_later(junction):
    _, board = junction
    west, east, south = (_mouth(board, s) for s in ("west", "east", "south"))
    claims = {
        "g": Claim("g", 0, 10, 0, south, west, 1, "granted"),
        "i": Claim("i", 1, 10, 0, east, west, 2, "inside"),
        "w": Claim("w", 2, 10, 0, west, east, 3, "request"),
    }
    _table(board, claims)
    assert coming_out(board, "w", claims["w"], ["g", "i", "w"]) == "i"
    assert coming_out(board, "w", claims["w"], ["g", "w"]) == "g"  # i no longer acts
    assert coming_out(board, "w", claims["w"], ["w"]) is None


@pytest.mark.slow
def test_junction_of_20_whose_exits_jammed_all_arrive_without_contact():
    """``junction:n_robots=20``, layout 23827898 (bench seed 0, episode 4), issue 9's
    env options: before this rule 12 of 20 robots arrived (the robots waiting in the
    west room stood in front of its mouth and the robots coming out stood in the
    mouth for the rest of the episode); now every robot arrives, with zero contacts by
    the independent oracle."""
    label, seed = "junction:n_robots=20", 23827898
    sc = resolve_scenario(label, seed)
    env = zonoenv.parallel_env(
        sc, start_noise=[0.02, 0.02, 0.02], start_time_jitter=0.5, terminate_on_collision=False
    )
    cache = ControllerCache(os.environ.get("ZONOENV_CACHE", os.path.expanduser("~/.cache/zonoenv")))
    policy = AbstractionController(cache=cache, progress=False)
    rec = run_episode(env, policy, seed=seed)
    arrived = sum(bool(i["reached"]) for i in rec["final"].values())
    assert arrived == len(sc.robots), f"{arrived}/{len(sc.robots)} arrived"
    report = find_contacts(sc, rec["poses"], rec["actions"], env.start_times)
    assert report.contacts == [] and rec["collisions"] == []
