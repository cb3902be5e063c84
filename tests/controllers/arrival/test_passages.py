"""The passages of a map (controllers/arrival/passages.py), against the generators'
own geometry: a corridor's lane, a junction's four arm ends, every door of a doorways
map and nothing else, a dead end's one mouth."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from controllers.arrival.passages import DOOR_DEPTH, PassageKind, find_passages
from zonoenv.scenario import load
from zonoenv.scenarios import corridor

from .maps import pocket


def _find(sc):
    return find_passages(sc.bounds, sc.obstacle_union)


def test_the_passage_of_a_corridor_map_is_exactly_its_corridor():
    s = corridor(4, seed=0)
    (p,) = _find(s)
    walls = sorted(s.obstacles, key=lambda o: o.coords[2])
    x0, x1, _, y0 = walls[0].coords
    lane = shapely.box(x0, y0, x1, walls[1].coords[2])  # the lane between the walls
    assert p.kind is PassageKind.CORRIDOR and p.in_file
    assert p.zone.symmetric_difference(lane).area < 1e-9
    assert len(p.mouths) == 2 and abs(p.mouths[0, 1] - p.mouths[1, 1]) < 1e-6
    assert shapely.contains_xy(p.apron, *p.mouths[0]) and not p.contains(*p.mouths[0] - [1.5, 0])


def test_the_junction_has_its_four_arm_ends_as_mouths():
    sc = load("junction:n_robots=10,seed=0")
    (p,) = _find(sc)
    size = sc.bounds[0][1]
    c, room = size / 2, 4.11
    want = np.array([(c, room), (room, c), (c, size - room), (size - room, c)])
    assert p.kind is PassageKind.JUNCTION and not p.in_file
    assert sorted(map(tuple, np.round(p.mouths, 1))) == sorted(map(tuple, np.round(want, 1)))


def _gaps(sc) -> list[shapely.Polygon]:
    """The door gaps of a doorways map, from its wall lines (the generator's geometry)."""
    (x0, x1), _ = sc.bounds
    free = shapely.box(x0, x0, x1, x1).difference(sc.obstacle_union)
    k = round(x1 / 4.0)
    out = []
    for i in range(1, k):
        c = i * x1 / k
        for strip in (shapely.box(c - 0.1, 0, c + 0.1, x1), shapely.box(0, c - 0.1, x1, c + 0.1)):
            out += [p for p in shapely.get_parts(free.intersection(strip)) if p.area > 0.05]
    return out


@pytest.mark.parametrize("seed", [3, 11])
def test_every_door_of_a_doorways_map_is_found_and_nothing_else(seed):
    sc = load(f"doorways:n_robots=6,seed={seed}")
    doors = _find(sc)
    gaps = _gaps(sc)
    assert len(doors) == len(gaps) >= 4
    assert all(d.kind is PassageKind.DOOR for d in doors)
    for gap in gaps:
        (door,) = [d for d in doors if d.zone.buffer(1e-6).contains(gap)]
        depth = float(np.hypot(*(door.mouths[1] - door.mouths[0]))) / 2
        assert depth == pytest.approx(0.1 + DOOR_DEPTH)  # half the wall, then DOOR_DEPTH
        mid = door.mouths.mean(axis=0)
        assert gap.buffer(1e-6).contains(shapely.Point(mid))
    for label in ("maze:n_robots=10,seed=0",):
        s = load(label)
        assert all(p.kind is not PassageKind.DOOR for p in _find(s))
    assert find_passages(((0.0, 5.0), (0.0, 5.0)), None) == []


def test_a_dead_end_is_a_pocket_with_one_mouth():
    sc = pocket(seed=2)
    (p,) = _find(sc)
    assert p.kind is PassageKind.POCKET and p.in_file
    assert p.mouths.shape == (1, 2) and p.mouths[0, 0] == pytest.approx(5.0, abs=1e-3)
