"""ORCAPolicy: RVO2's ORCA through pyrvo, tracked by unicycles; contacts judged by the oracle."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import shapely
from shapely.geometry import LinearRing

import zonoenv
from controllers.base import run_episode
from controllers.baselines import ORCAPolicy
from controllers.baselines.orca import disk_polygon, obstacle_polygons
from controllers.evaluation.policies import make_policy
from zonoenv.errors import DependencyNotInstalled

from ..coordination.oracle import find_contacts

pyrvo = pytest.importorskip("pyrvo")
ROOT = Path(__file__).resolve().parents[3]


def _episode(
    scenario: str, seed: int, noise: float = 0.0, jitter: float = 0.0, **kw
) -> tuple[dict, object, object]:
    env = zonoenv.parallel_env(scenario, start_noise=noise, start_time_jitter=jitter)
    rec = run_episode(env, ORCAPolicy(**kw), seed=seed)
    report = find_contacts(env.scenario, rec["poses"], rec["actions"], env.start_times)
    return rec, report, env


def _min_separation(poses: np.ndarray) -> float:
    """Smallest centre distance over recorded poses ``(T + 1, n, 3)`` [m]."""
    p = poses[:, :, :2]
    d = np.linalg.norm(p[:, :, None] - p[:, None], axis=-1)
    n = p.shape[1]
    d[:, np.arange(n), np.arange(n)] = np.inf
    return float(d.min())


@pytest.mark.parametrize(("seed", "noise"), [(0, 0.0), (1, 0.02), (2, 0.02), (3, 0.02)])
def test_crossing_no_contact_and_all_arrive(seed: int, noise: float) -> None:
    """As shipped, and with the bench's start noise and start-time jitter."""
    rec, report, env = _episode("crossing", seed, noise, jitter=0.5 if noise else 0.0)
    assert report.safe, report.contacts
    assert not report.mismatches
    assert all(f["reached"] for f in rec["final"].values())
    radius = 2 * env.scenario.robots[0].radius
    assert _min_separation(rec["poses"]) > radius


def _holonomic_circle(n: int = 8) -> tuple[float, int, float]:
    """ORCA itself (RVO2 moving holonomic agents) on ``circle_swap:n=...``'s starts and goals.

    With ORCAPolicy's default horizons and margin, the sensing radius as neighbour
    distance, and straight-line preferred velocities (the routes of open space).

    Returns the smallest centre distance [m] (exact for straight segments between
    steps, sampled finely), how many agents came within 5 cm of their goal centre,
    and the time [s] it took.
    """
    s = zonoenv.parallel_env(f"circle_swap:n={n}").scenario
    p = ORCAPolicy()
    th, th_obst, margin = p.time_horizon, p.time_horizon_obst, p.margin
    sim = pyrvo.RVOSimulator()
    sim.set_time_step(s.tau)
    (x0, x1), (y0, y1) = s.bounds
    sim.add_obstacle([(x0, y0), (x0, y1), (x1, y1), (x1, y0)])
    sim.process_obstacles()
    goals = np.array([[r.goal.polygon.centroid.x, r.goal.polygon.centroid.y] for r in s.robots])
    for r in s.robots:
        sim.add_agent(
            (r.start[0], r.start[1]), s.sensing_radius, n, th, th_obst, r.radius + margin, 1.0
        )
    pos = np.array([r.start[:2] for r in s.robots], dtype=float)
    sep, t = np.inf, 0.0
    frac = np.linspace(0.0, 1.0, 11)[:, None, None]
    while t < s.max_time:
        d = goals - pos
        dist = np.hypot(d[:, 0], d[:, 1])
        if (dist < 0.05).all():
            break
        pref = d * (np.minimum(1.0, dist / s.tau) / np.maximum(dist, 1e-12))[:, None]
        for i in range(n):
            sim.set_agent_pref_velocity(i, tuple(pref[i]))
        sim.do_step()
        new = np.array([sim.get_agent_position(i).to_tuple() for i in range(n)])
        path = pos[None] + frac * (new - pos)[None]  # (11, n, 2)
        dd = np.linalg.norm(path[:, :, None] - path[:, None], axis=-1)
        dd[:, np.arange(n), np.arange(n)] = np.inf
        sep = min(sep, float(dd.min()))
        pos, t = new, t + s.tau
    arrived = int((np.hypot(*(goals - pos).T) < 0.05).sum())
    return sep, arrived, t


def test_holonomic_orca_circle_swap_has_no_contact() -> None:
    """The guarantee ORCA gives holonomic agents, on the same scenario (the reference)."""
    sep, arrived, _ = _holonomic_circle()
    assert sep > 0.2
    assert arrived == 8


def test_circle_swap_no_contact_and_tracking_cost(capsys) -> None:
    """Unicycles tracking ORCA on circle_swap:n=8: no contact, and what tracking costs.

    The cost is printed beside the holonomic reference (ORCA moving the agents
    itself): arrivals, time, and the smallest centre distance.
    """
    holo_sep, holo_arrived, holo_time = _holonomic_circle()
    rows = []
    for seed in range(1):  # the scenario's starts are exact: every seed is the same episode
        rec, report, env = _episode("circle_swap:n=8", seed)
        assert report.safe, report.contacts
        assert not report.mismatches
        assert all(f["reached"] for f in rec["final"].values())
        sep = _min_separation(rec["poses"])
        assert sep > 2 * env.scenario.robots[0].radius
        rows.append((seed, rec["steps"] * env.scenario.tau, sep))
    with capsys.disabled():
        print(f"\nholonomic ORCA: {holo_arrived}/8 arrived in {holo_time:.1f} s, ", end="")
        print(f"min sep {holo_sep:.3f} m")
        for seed, t, sep in rows:
            print(f"unicycle seed {seed}: 8/8 arrived in {t:.1f} s, min sep {sep:.3f} m")


@pytest.mark.parametrize("scenario", ["crossing", "circle_swap:n=8"])
def test_stop_when_infeasible_has_no_contact_under_bench_variation(scenario: str) -> None:
    """The bench's start noise and start-time jitter: with ``infeasible="stop"``, no contact."""
    for seed in range(3):
        _, report, _ = _episode(scenario, seed, noise=0.02, jitter=0.5, infeasible="stop")
        assert report.safe, (seed, report.contacts)


def test_agents_sense_what_the_env_reports() -> None:
    """Each ORCA agent's neighbours are exactly the env's moving neighbours within R."""
    env = zonoenv.parallel_env("circle_swap:n=8")
    policy = ORCAPolicy()
    observations, infos = env.reset(seed=0)
    policy.reset(env, 0)
    radius = env.scenario.sensing_radius
    checked = 0
    for _ in range(20):
        act = policy.act(observations, infos)
        agents = [a for a in observations if a in env.agents]
        sim = policy._sim
        for a in agents:
            i = env.possible_agents.index(a)
            got = {
                env.possible_agents[sim.get_agent_agent_neighbor(i, k)]
                for k in range(sim.get_agent_num_agent_neighbors(i))
            }
            moving = {b for b in agents if b != a and infos[b]["active"]}
            dist = {
                b: float(np.hypot(*(infos[b]["pose"][:2] - infos[a]["pose"][:2]))) for b in moving
            }
            want = set(infos[a]["neighbors"]) & moving
            # RVO2 works in float32: a robot within 1 mm of R may fall either side
            edge = {b for b in moving if abs(dist[b] - radius) < 1e-3}
            assert got - edge == want - edge
            checked += len(want)
        observations, _, _, _, infos = env.step(act)
        if not env.agents:
            break
    assert checked > 0


def test_obstacle_polygons_orientation() -> None:
    s = zonoenv.parallel_env("crossing").scenario
    polys = obstacle_polygons(s)
    *obstacles, walls = polys
    assert len(obstacles) == 4
    assert all(LinearRing(p).is_ccw for p in obstacles)
    assert not LinearRing(walls).is_ccw
    assert shapely.Polygon(walls).equals(shapely.box(0.0, 0.0, 12.0, 12.0))
    union = shapely.union_all([shapely.Polygon(p) for p in obstacles])
    assert union.symmetric_difference(s.obstacle_union).area < 1e-9


def test_disk_polygon_contains_the_disk() -> None:
    poly = shapely.Polygon(disk_polygon(1.0, 2.0, 0.3))
    assert LinearRing(poly.exterior.coords).is_ccw
    assert poly.contains(shapely.Point(1.0, 2.0).buffer(0.3 - 1e-9, 64))
    assert poly.exterior.distance(shapely.Point(1.0, 2.0)) == pytest.approx(0.3)


def test_actions_inside_the_input_box() -> None:
    rec, _, env = _episode("crossing", 0)
    a = rec["actions"]
    r = env.scenario.robots[0]
    ok = np.isnan(a) | (
        (a >= [r.v_range[0], r.omega_range[0]]) & (a <= [r.v_range[1], r.omega_range[1]])
    )
    assert ok.all()


@pytest.mark.parametrize(
    "kw",
    [
        {"margin": -0.1},
        {"time_horizon": 0.0},
        {"heading_gain": 1.5},
        {"max_neighbors": 0},
        {"infeasible": "brake"},
    ],
)
def test_bad_parameters(kw: dict) -> None:
    with pytest.raises(ValueError, match=next(iter(kw))):
        ORCAPolicy(**kw)


def test_selectable_by_name() -> None:
    assert isinstance(make_policy("orca:margin=0.05"), ORCAPolicy)


def test_missing_pyrvo_names_the_extra() -> None:
    """With pyrvo unimportable, ORCAPolicy() and `bench`'s `orca` say what to install."""
    code = textwrap.dedent(
        """
        import sys

        class Block:
            def find_spec(self, name, path=None, target=None):
                if name == "pyrvo" or name.startswith("pyrvo."):
                    raise ImportError("blocked for the test: " + name)
                return None

        sys.meta_path.insert(0, Block())
        from controllers.baselines import ORCAPolicy
        from controllers.evaluation.policies import make_policy
        from zonoenv.errors import DependencyNotInstalled
        for make in (ORCAPolicy, lambda: make_policy("orca")):
            try:
                make()
            except DependencyNotInstalled as err:
                print("ERR", err)
            else:
                print("NO ERROR")
        """
    )
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0, out.stderr
    lines = out.stdout.strip().splitlines()
    assert len(lines) == 2
    for line in lines:
        assert line.startswith("ERR ")
        assert "pip install 'zonoenv[baselines]'" in line and "pyrvo" in line
    assert issubclass(DependencyNotInstalled, ImportError)
