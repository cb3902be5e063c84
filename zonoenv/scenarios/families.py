"""Scenario families with walls: mazes, rooms joined by doors, corridors, junctions.

Each family is a generator loadable by name (``load("maze:n_robots=5,seed=0")``),
takes ``n_robots``, ``size`` [m] and ``seed`` (plus its own shape parameters),
is deterministic in its arguments and always valid in the sense of
:mod:`zonoenv.scenarios.layout` (disjoint starts clear of obstacles, goals
reachable at the controller's margin even with the others parked), or raises
a ValueError naming the argument or saying that the robots do not fit. The
open-space families (packed and staggered starts) are in
:mod:`zonoenv.scenarios.crowds`.

Walls are 0.2 m boxes. In rooms (doorways, corridor, junction) starts and goals
sit on slots 1.5 m apart (a parked robot's goal box grown by its radius then
leaves the 0.6 m a passing robot needs at the 0.3 m margin) at least 0.45 m from
the walls, as ``random`` keeps them; in the end rooms of corridor and junction the
goals take the slots farthest from the room's mouth and the starts the nearest,
because the controller plans around a parked robot as a box of about 1.1 m (its
eps-box grown by the margin, see ``DeadlockResolver._avoid_parked``): one parked
next to the mouth of a 1 m corridor closes it for the robots still to come. In a
maze each start and goal has a cell of its own, within 0.1 m of its centre. Every
family's ``[abstraction]`` table is the shipped one (eps 0.2 m, horizon 3) and its
sensing radius 1.5 m, as in ``random``, ``circle_swap`` and ``corridor_swap`` (above
the 0.8 m that the controller's sensing precondition needs at radius 0.1 m, 1 m/s,
tau 0.3 s).
"""

from __future__ import annotations

import math

import numpy as np
import shapely

from zonoenv.scenario.model import Scenario
from zonoenv.scenarios.generators import _check_int, _check_real
from zonoenv.scenarios.layout import (
    CLEARANCE,
    ROOM_PITCH,
    SENSING_RADIUS,
    Layout,
    all_walls,
    assign_rooms,
    box,
    common_args,
    generate,
    goal_size_arg,
    grid_distances,
    grid_walls,
    lattice,
    polygon_region,
    room_slots,
    slot_area,
    spanning_passages,
    to_scenario,
    xxyy,
)

_GOAL = 0.6  # [m] default goal side


def maze(
    n_robots: int = 5,
    size: float | None = None,
    seed: int = 0,
    cell: float = 2.0,
    loops: float = 0.1,
    goal_size: float = _GOAL,
    sensing_radius: float = SENSING_RADIUS,
) -> Scenario:
    """A random maze: a perfect maze on a grid of cells (plus a few loops), one robot per cell.

    Args:
        n_robots: number of robots (at most half the cells).
        size: side of the square workspace [m] (``>= 4``); default
            ``cell * max(6, ceil(sqrt(2.5 n_robots)))`` (12 m up to 14 robots), grown
            by one cell at a time (at most :data:`MAZE_GROWTH`) while no layout at that
            size passes the placement checks (dense mazes: e.g. 40 robots in 100 cells);
            a given ``size`` is never changed.
        seed: random seed (``>= 0``).
        cell: least side of a maze cell [m] (``>= 1.6``); the grid has
            ``floor(size / cell)`` cells a side, walls 0.2 m thick.
        loops: probability that a wall of the perfect maze is opened too (``0..1``).
        goal_size: side of the square goals [m] (``<= 0.6``).
        sensing_radius: R [m].
    """
    fn = "maze"
    cell = _check_real(fn, "cell", cell, 1.6, strict=False)
    if size is not None or not isinstance(n_robots, int) or n_robots < 1:
        return _maze(n_robots, size, seed, cell, loops, goal_size, sensing_radius)
    side = max(6, math.ceil(math.sqrt(2.5 * n_robots)))
    for grow in range(MAZE_GROWTH + 1):
        size = cell * (side + grow)
        try:
            return _maze(n_robots, size, seed, cell, loops, goal_size, sensing_radius)
        except ValueError as err:
            if grow == MAZE_GROWTH or "could not place the robots" not in str(err):
                raise
    raise AssertionError("unreachable")  # pragma: no cover


MAZE_GROWTH = 4
"""Cells a default-sized maze may grow by, one at a time, where no layout passes."""


def _maze(
    n_robots: object,
    size: object,
    seed: object,
    cell: float,
    loops: float,
    goal_size: float,
    sensing_radius: float,
) -> Scenario:
    """:func:`maze` at one ``size`` (checked here; ``cell`` checked by the caller)."""
    fn = "maze"
    n_robots, size, seed = common_args(fn, n_robots, size, seed, 4.0)
    loops = _check_real(fn, "loops", loops, 0.0, strict=False)
    if loops > 1.0:
        raise ValueError(f"{fn}: loops must be a probability in [0, 1], got {loops!r}")
    goal_size = goal_size_arg(fn, goal_size)
    sensing_radius = _check_real(fn, "sensing_radius", sensing_radius, 0.0)
    k = int(size // cell)
    if k < 2 or 2 * n_robots > k * k:
        raise ValueError(
            f"{fn}: n_robots must be at most {k * k // 2} in a {size:g} m maze of "
            f"{cell:g} m cells (one start or goal per cell), got {n_robots!r}; use a larger size"
        )
    pitch = size / k
    route = [0.0]

    def draw(rng: np.random.Generator) -> Layout:
        opened = spanning_passages(rng, k, loops)
        obstacles = grid_walls(k, pitch, 0.2, size, all_walls(k) - opened)
        cells = rng.permutation(k * k)[: 2 * n_robots]
        centres = np.column_stack([(cells % k + 0.5) * pitch, (cells // k + 0.5) * pitch])
        jitter = rng.uniform(-0.1, 0.1, size=(2 * n_robots, 2))
        pts = centres + jitter
        theta = rng.uniform(-math.pi, math.pi, n_robots)
        hops = [
            grid_distances(k, opened, int(a))[int(b)]
            for a, b in zip(cells[:n_robots], cells[n_robots:], strict=True)
        ]
        route[0] = (max(hops) + 1) * pitch
        starts = np.column_stack([pts[:n_robots], theta])
        return Layout((size, size), obstacles, starts, pts[n_robots:])

    layout = generate(fn, seed, draw, goal_size, "use a larger size or fewer robots")
    return to_scenario(
        layout,
        name=f"maze_{n_robots}r_{size:g}m_s{seed}",
        description=f"A {k} x {k} maze of {pitch:g} m cells with {n_robots} robots "
        f"(maze(n_robots={n_robots}, size={size:g}, seed={seed}, cell={cell:g}, loops={loops:g})).",
        goal_size=goal_size,
        sensing_radius=sensing_radius,
        max_time=max(60.0, 3.0 * route[0] + 20.0),
        zonotopes=k * k,  # one covering cell per maze cell: walls lie on the lattice lines
    )


def doorways(
    n_robots: int = 6,
    size: float | None = None,
    seed: int = 0,
    room: float = 4.0,
    door: float = 1.0,
    extra_doors: float = 0.25,
    goal_size: float = _GOAL,
    sensing_radius: float = SENSING_RADIUS,
) -> Scenario:
    """A grid of rooms joined by doors; every robot goes to another room.

    The doors of a random spanning tree of the rooms connect them all; each
    other wall gets a door with probability ``extra_doors``. A door sits at a
    random place along its wall, away from the corners.

    Args:
        n_robots: number of robots.
        size: side of the square workspace [m] (``>= 4``); default
            ``room * max(3, ceil(sqrt(0.65 n_robots)))`` (12 m up to 13 robots).
        seed: random seed (``>= 0``).
        room: least side of a room [m] (``>= door + 2``).
        door: door width [m] (``>= 0.8``: the controller needs 0.6 m plus its cells).
        extra_doors: probability of a door in a wall off the spanning tree (``0..1``).
        goal_size: side of the square goals [m] (``<= 0.6``).
        sensing_radius: R [m].
    """
    fn = "doorways"
    door = _check_real(fn, "door", door, 0.8, strict=False)
    room = _check_real(fn, "room", room, door + 2.0, strict=False)
    if size is None and isinstance(n_robots, int) and n_robots >= 1:
        size = room * max(3, math.ceil(math.sqrt(0.65 * n_robots)))
    n_robots, size, seed = common_args(fn, n_robots, size, seed, 4.0)
    extra = _check_real(fn, "extra_doors", extra_doors, 0.0, strict=False)
    if extra > 1.0:
        raise ValueError(f"{fn}: extra_doors must be a probability in [0, 1], got {extra!r}")
    goal_size = goal_size_arg(fn, goal_size)
    sensing_radius = _check_real(fn, "sensing_radius", sensing_radius, 0.0)
    k = int(size // room)
    if k < 2:
        raise ValueError(f"{fn}: size must be at least 2 rooms ({2 * room:g} m), got {size!r}")
    pitch = size / k
    hint = "use a larger size or fewer robots"
    ws = shapely.box(0.0, 0.0, size, size)

    def draw(rng: np.random.Generator) -> Layout | None:
        opened = spanning_passages(rng, k, extra)
        obstacles = []
        for a, b in sorted(all_walls(k)):
            vertical = b == a + 1
            c = (a % k + 1) * pitch if vertical else (a // k + 1) * pitch
            lo = (a // k if vertical else a % k) * pitch
            cuts = [(lo, lo + pitch)]
            if (a, b) in opened:  # a door away from the corners (the 0.3 m margin fits)
                t = rng.uniform(lo + 0.1 + door / 2 + 0.5, lo + pitch - 0.1 - door / 2 - 0.5)
                cuts = [(lo, t - door / 2), (t + door / 2, lo + pitch)]
            for u0, u1 in cuts:
                u0, u1 = max(0.0, u0 - 0.1), min(size, u1 + 0.1)
                obstacles.append(
                    box(c - 0.1, c + 0.1, u0, u1) if vertical else box(u0, u1, c - 0.1, c + 0.1)
                )
        area = slot_area(ws, obstacles, CLEARANCE)
        slots = []
        for r in range(k * k):
            x0, y0 = (r % k) * pitch, (r // k) * pitch
            pts = lattice(
                area.intersection(shapely.box(x0, y0, x0 + pitch, y0 + pitch)), ROOM_PITCH
            )
            slots.append(pts[rng.permutation(len(pts))])
        used = [0] * (k * k)
        starts, goals = [], []
        for _ in range(n_robots):
            free = [r for r in range(k * k) if used[r] < len(slots[r])]
            if len(free) < 2:
                return None
            a, b = rng.choice(free, size=2, replace=False)
            for r, out in ((a, starts), (b, goals)):
                out.append(slots[r][used[r]])
                used[r] += 1
        theta = rng.uniform(-math.pi, math.pi, n_robots)
        return Layout((size, size), obstacles, np.column_stack([starts, theta]), np.array(goals))

    layout = generate(fn, seed, draw, goal_size, hint)
    return to_scenario(
        layout,
        name=f"doorways_{n_robots}r_{size:g}m_s{seed}",
        description=f"{k} x {k} rooms of {pitch:g} m joined by {door:g} m doors, {n_robots} "
        f"robots changing rooms (doorways(n_robots={n_robots}, size={size:g}, seed={seed})).",
        goal_size=goal_size,
        sensing_radius=sensing_radius,
        max_time=max(60.0, 6.0 * size + 4.0 * n_robots),
        zonotopes=(2 * k) ** 2,  # two covering cells a room side: walls on the lattice lines
    )


def corridor(
    n_robots: int = 4,
    size: float | None = None,
    seed: int = 0,
    width: float = 1.0,
    room: float | None = None,
    goal_size: float = _GOAL,
    sensing_radius: float = SENSING_RADIUS,
) -> Scenario:
    """Two rooms joined by one corridor without a passing bay; the robots swap ends.

    Half the robots start in each room and go to the other. At the default
    width of 1.0 m two robots cannot pass each other in the corridor under the
    controller's margins (see ``corridor_swap``), and there is no bay to wait in:
    one side must wait in its room.

    Args:
        n_robots: number of robots (``>= 2``).
        size: workspace length [m] (``>= 2 room + 2``); default ``max(14, 2 room + 8)``.
            The height is what the rooms' slots need (at least 3 m).
        seed: random seed (``>= 0``): the corridor's height and the slots.
        width: corridor width [m] (``>= 0.8``).
        room: depth of each end room [m] (``>= 2``); default: about square rooms that
            hold the fleet's slots (3 m up to 4 robots).
        goal_size: side of the square goals [m] (``<= 0.6``).
        sensing_radius: R [m].
    """
    fn = "corridor"
    n_robots = _check_int(fn, "n_robots", n_robots, 2)
    edge = 2 * (CLEARANCE + 0.1)  # [m] a room's slots keep this from its walls
    if room is None:
        room = round(max(3.0, (math.ceil(math.sqrt(n_robots)) - 1) * ROOM_PITCH + edge + 0.01), 4)
    room = _check_real(fn, "room", room, 2.0, strict=False)
    if size is None:
        size = max(14.0, 2 * room + 8.0)
    _, size, seed = common_args(fn, n_robots, size, seed, 2 * room + 2.0)
    width = _check_real(fn, "width", width, 0.8, strict=False)
    goal_size = goal_size_arg(fn, goal_size)
    sensing_radius = _check_real(fn, "sensing_radius", sensing_radius, 0.0)
    cols = max(1, int((room - edge) / ROOM_PITCH + 1e-9) + 1)
    rows = math.ceil(n_robots / cols)
    height = round(max(3.0, width + 2.0, (rows - 1) * ROOM_PITCH + edge + 0.01), 4)

    def draw(rng: np.random.Generator) -> Layout | None:
        yc = rng.uniform(width / 2 + 0.2, height - width / 2 - 0.2)
        obstacles = []
        if yc - width / 2 > 0.05:
            obstacles.append(box(room, size - room, 0.0, yc - width / 2))
        if yc + width / 2 < height - 0.05:
            obstacles.append(box(room, size - room, yc + width / 2, height))
        rooms = [room_slots(0.0, room, 0.0, height), room_slots(size - room, size, 0.0, height)]
        sides = [i % 2 for i in range(n_robots)]
        got = assign_rooms(rng, rooms, n_robots, sides, mouths=[(room, yc), (size - room, yc)])
        if got is None:
            return None
        starts, goals = np.array(got[0]), np.array(got[1])
        toward = np.where(np.array(sides) == 0, 0.0, math.pi)
        theta = toward + rng.uniform(-0.5, 0.5, n_robots)
        return Layout((size, height), obstacles, np.column_stack([starts, theta]), goals)

    layout = generate(fn, seed, draw, goal_size, "use a larger room or fewer robots")
    length = size - 2 * room
    return to_scenario(
        layout,
        name=f"corridor_{n_robots}r_{size:g}m_s{seed}",
        description=f"{n_robots} robots swap the ends of a {length:g} m corridor {width:g} m wide "
        f"with no passing bay (corridor(n_robots={n_robots}, size={size:g}, seed={seed})).",
        goal_size=goal_size,
        sensing_radius=sensing_radius,
        max_time=max(90.0, 2.0 * size + 1.5 * n_robots * length),
    )


def junction(
    n_robots: int = 6,
    size: float | None = None,
    seed: int = 0,
    kind: str = "x",
    width: float = 1.2,
    room: float | None = None,
    goal_size: float = _GOAL,
    sensing_radius: float = SENSING_RADIUS,
) -> Scenario:
    """Corridors meeting at a T or an X junction, a room at each arm's end.

    The X has arms to the four sides; the T to the left, right and bottom
    (its top is wall). Each robot starts in one room and goes to another,
    so the routes meet at the junction.

    Args:
        n_robots: number of robots.
        size: side of the square workspace [m] (``>= 3 room + 1``: arms of 0.5 m
            at least); default ``max(12, 3 room + 2)``.
        seed: random seed (``>= 0``).
        kind: ``"x"`` or ``"t"``.
        width: corridor width [m] (``>= 0.8``).
        room: side of each end room [m] (``>= 2``); default: the least that holds
            the fleet's slots with one to spare per room (3 m up to 3 robots a room).
        goal_size: side of the square goals [m] (``<= 0.6``).
        sensing_radius: R [m].
    """
    fn = "junction"
    if kind not in ("x", "t"):
        raise ValueError(f"{fn}: kind must be 'x' or 't', got {kind!r}")
    arms = 4 if kind == "x" else 3
    if room is None and isinstance(n_robots, int) and n_robots >= 1:
        side = math.ceil(math.sqrt(math.ceil(2 * n_robots / arms) + 1))
        room = round(max(3.0, (side - 1) * ROOM_PITCH + 2 * (CLEARANCE + 0.1) + 0.01), 4)
    room = _check_real(fn, "room", room, 2.0, strict=False)
    if size is None:
        size = round(max(12.0, 3 * room + 2.0), 4)
    n_robots, size, seed = common_args(fn, n_robots, size, seed, 3 * room + 1.0)
    width = _check_real(fn, "width", width, 0.8, strict=False)
    if width > room:
        raise ValueError(f"{fn}: width must be <= room ({room:g} m), got {width!r}")
    goal_size = goal_size_arg(fn, goal_size)
    sensing_radius = _check_real(fn, "sensing_radius", sensing_radius, 0.0)
    c, h, q = size / 2, width / 2, room / 2
    rooms_box = [
        (0.0, room, c - q, c + q),
        (size - room, size, c - q, c + q),
        (c - q, c + q, 0.0, room),
    ]
    free = [shapely.box(0.0, c - h, size, c + h), shapely.box(c - h, 0.0, c + h, c + h)]
    if kind == "x":
        rooms_box.append((c - q, c + q, size - room, size))
        free[1] = shapely.box(c - h, 0.0, c + h, size)
    free += [shapely.box(x0, y0, x1, y1) for x0, x1, y0, y1 in rooms_box]
    solid = shapely.box(0.0, 0.0, size, size).difference(shapely.union_all(free))
    obstacles = [
        box(*xxyy(p.bounds)) if abs(p.area - shapely.envelope(p).area) < 1e-9 else polygon_region(p)
        for p in shapely.get_parts(shapely.normalize(solid))
    ]
    slots = [room_slots(*b) for b in rooms_box]
    mouths = [(room, c), (size - room, c), (c, room), (c, size - room)][:arms]

    def draw(rng: np.random.Generator) -> Layout | None:
        sides = list(rng.permutation(n_robots) % arms)
        got = assign_rooms(rng, slots, n_robots, sides, mouths=mouths)
        if got is None:
            return None
        starts, goals = np.array(got[0]), np.array(got[1])
        toward = np.arctan2(c - starts[:, 1], c - starts[:, 0])
        theta = toward + rng.uniform(-0.5, 0.5, n_robots)
        return Layout((size, size), obstacles, np.column_stack([starts, theta]), goals)

    layout = generate(fn, seed, draw, goal_size, "use a larger room or fewer robots")
    return to_scenario(
        layout,
        name=f"junction_{kind}_{n_robots}r_{size:g}m_s{seed}",
        description=f"{n_robots} robots cross a {kind.upper()} junction of {width:g} m corridors "
        f"between end rooms (junction(n_robots={n_robots}, size={size:g}, seed={seed}, "
        f"kind={kind}).",
        goal_size=goal_size,
        sensing_radius=sensing_radius,
        max_time=max(60.0, 4.0 * size + 3.0 * n_robots),
    )
