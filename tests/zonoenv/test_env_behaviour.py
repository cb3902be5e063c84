"""What a user relies on: timing, motion, episode end, rewards, infos, observations."""

from __future__ import annotations

import math

import numpy as np
import pytest
from gymnasium.utils.env_checker import data_equivalence

import zonoenv
from zonoenv import dynamics
from zonoenv.errors import EnvStateError

from .env_helpers import box_scenario, random_actions

# numerical trouble (overflow, division by zero, invalid values) is a bug here
pytestmark = pytest.mark.filterwarnings("error::RuntimeWarning")

ZERO = np.zeros(2, dtype=np.float32)


def one_robot(start=(2.0, 5.0, 0.0), goal=(8.0, 9.0, 8.0, 9.0), **kw):
    return box_scenario([{"start": start, "goal": goal}], **kw)


def rollout(env, seed, rng_seed, steps=None):
    """A whole episode with seeded random actions; every output of every step."""
    rng = np.random.default_rng(rng_seed)
    out = [env.reset(seed=seed)]
    k = 0
    while env.agents and (steps is None or k < steps):
        out.append(env.step(random_actions(env, rng)))
        out.append(env.poses.copy())
        k += 1
    return out


# ----------------------------------------------------------------------------- determinism


@pytest.mark.parametrize("name", ["paper", "crossing", "random"])
def test_seeded_runs_are_identical_over_whole_episodes(name):
    opts = {"start_noise": (0.05, 0.05, 0.1), "start_time_jitter": 0.5}
    a = rollout(zonoenv.parallel_env(name, **opts), seed=7, rng_seed=1)
    b = rollout(zonoenv.parallel_env(name, **opts), seed=7, rng_seed=1)
    assert len(a) == len(b) > 3
    assert data_equivalence(a, b)


def test_seed_changes_noisy_starts_and_reset_without_seed_continues():
    env = zonoenv.parallel_env("paper", start_noise=0.05, start_time_jitter=0.3)
    env.reset(seed=1)
    p1, t1 = env.poses.copy(), env.start_times
    env.reset(seed=2)
    assert not np.array_equal(p1, env.poses)
    env.reset(seed=1)
    np.testing.assert_array_equal(p1, env.poses)
    np.testing.assert_array_equal(t1, env.start_times)
    env.reset()  # continues the stream: a new draw
    assert not np.array_equal(p1, env.poses)


def test_without_noise_starts_are_the_scenario_starts():
    env = zonoenv.parallel_env("paper")
    env.reset(seed=3)
    s = env.scenario
    np.testing.assert_array_equal(env.poses[:, :2], [r.start[:2] for r in s.robots])
    np.testing.assert_array_equal(env.start_times, [r.start_time for r in s.robots])


def test_noisy_starts_are_valid():
    # Three robots packed near a wall and an obstacle: large noise must be redrawn.
    s = box_scenario(
        [
            {"start": (0.5, 5.0, 0.0), "goal": (8, 9, 8, 9)},
            {"start": (0.5, 5.3, 0.0), "goal": (8, 9, 6, 7)},
            {"start": (0.8, 5.15, 0.0), "goal": (8, 9, 1, 2)},
        ],
        obstacles=[(1.0, 1.5, 4.0, 6.0)],
    )
    env = zonoenv.parallel_env(s, start_noise=0.3)
    world = env.world
    for seed in range(20):
        env.reset(seed=seed)
        p = env.poses
        for i, (x, y, _) in enumerate(p):
            r = s.robots[i].radius
            assert 0 + r <= x <= 10 - r and 0 + r <= y <= 10 - r
            assert world.obstacle_distance(x, y) >= r
        d = np.hypot(*(p[:, None, :2] - p[None, :, :2]).transpose(2, 0, 1))
        np.fill_diagonal(d, np.inf)
        assert d.min() >= 0.2
        assert (np.abs(env.poses[:, 2]) <= math.pi).all()


# ----------------------------------------------------------------------------- time and motion


def test_start_steps_use_integer_arithmetic():
    """2.1 s / 0.3 s is 7.000000000000001 in floats; the robot starts at step 7."""
    env = zonoenv.parallel_env("paper")
    _, infos = env.reset(seed=0)
    assert [infos[a]["active"] for a in env.agents] == [True, False, False]
    go = np.array([1.0, 0.0], dtype=np.float32)
    start1 = env.poses[1].copy()
    for k in range(30):
        _, _, _, _, infos = env.step(dict.fromkeys(env.agents, go))
        # after step k, the next step is k + 1
        assert infos["robot_1"]["active"] == (k + 1 >= 7)
        assert infos["robot_2"]["active"] == (k + 1 >= 21)
        if k + 1 <= 7:
            np.testing.assert_array_equal(env.poses[1], start1)  # still, action ignored
        if not {"robot_1", "robot_2"} <= set(env.agents):
            break
    assert not np.array_equal(env.poses[1], start1)


def test_a_step_is_the_exact_flow():
    env = zonoenv.parallel_env(one_robot(start=(5.0, 5.0, 0.4)))
    env.reset(seed=0)
    for u in ([0.7, 1.1], [1.0, 0.0], [0.3, -1.5], [0.0, 0.8]):
        before = env.poses[0].copy()
        env.step({"robot_0": np.array(u)})
        ref = dynamics.flow(before, u, 0.3)
        ref[2] = dynamics.wrap_angle(ref[2])
        np.testing.assert_allclose(env.poses[0], ref, rtol=0, atol=1e-12)
    assert env.time == pytest.approx(1.2)
    assert env.step_count == 4
    assert env.tau == 0.3


def test_poses_are_read_only_snapshots():
    env = zonoenv.parallel_env("paper")
    env.reset(seed=0)
    p = env.poses
    with pytest.raises(ValueError):
        p[0, 0] = 3.0
    env.step(dict.fromkeys(env.agents, np.array([1.0, 0.5], np.float32)))
    assert p[0, 0] == 1.0  # the old array is unchanged
    assert env.poses[0, 0] != 1.0
    assert env.poses.shape == (3, 3) and env.poses.dtype == np.float64


def test_theta_is_wrapped():
    env = zonoenv.parallel_env(one_robot(start=(5.0, 5.0, 3.0)))
    env.reset(seed=0)
    for _ in range(10):
        env.step({"robot_0": np.array([0.0, 1.5])})
        assert -math.pi <= env.poses[0, 2] < math.pi


def test_standing_still_keeps_the_pose_bit_for_bit():
    env = zonoenv.parallel_env(one_robot(start=(5.0, 5.0, -math.pi)))
    env.reset(seed=0)
    p0 = env.poses.copy()
    for _ in range(50):
        env.step({"robot_0": ZERO})
    np.testing.assert_array_equal(env.poses, p0)


# ----------------------------------------------------------------------------- episode end


def test_goal_terminates_and_the_robot_stays_parked():
    s = box_scenario(
        [
            {"start": (2.0, 5.0, 0.0), "goal": (2.2, 3.0, 4.6, 5.4)},
            {"start": (3.6, 5.0, math.pi), "goal": (8, 9, 8, 9)},
        ]
    )
    env = zonoenv.parallel_env(s)
    env.reset(seed=0)
    _, rew, term, trunc, infos = env.step({"robot_0": np.array([1.0, 0.0]), "robot_1": ZERO})
    assert term == {"robot_0": True, "robot_1": False}
    assert trunc == {"robot_0": False, "robot_1": False}
    assert infos["robot_0"]["reached"] and not infos["robot_0"]["collided"]
    assert rew["robot_0"] > 10.0 - 1.0  # goal bonus
    assert env.agents == ["robot_1"]
    parked = env.poses[0].copy()
    # the parked robot is an obstacle: robot_1 drives into it and collides
    for _ in range(10):
        _, _, term, _, infos = env.step({"robot_1": np.array([1.0, 0.0])})
        np.testing.assert_array_equal(env.poses[0], parked)
        if term["robot_1"]:
            break
    assert infos["robot_1"]["collisions"][0]["other"] == "robot_0"
    gap = np.hypot(*(env.poses[1, :2] - parked[:2])) - 0.2
    assert 0.0 <= gap < 1e-9


def test_finished_agents_are_never_revived_and_need_no_action():
    env = zonoenv.parallel_env("paper")
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    gone: set[str] = set()
    while env.agents:
        _, _, term, trunc, _ = env.step(random_actions(env, rng))
        assert not (set(env.agents) & gone)
        gone |= {a for a in term if term[a] or trunc[a]}
    assert gone == set(env.possible_agents)


@pytest.mark.parametrize(
    ("start", "u", "other"),
    [
        ((0.5, 5.0, math.pi), [1.0, 0.0], "boundary"),
        ((3.5, 5.0, 0.0), [1.0, 0.0], "obstacle"),
        ((3.5, 5.0, 0.0), [1.0, 1.5], "obstacle"),
    ],
)
def test_collision_terminates_at_the_pose_of_first_contact(start, u, other):
    s = one_robot(start=start, obstacles=[(4.0, 4.2, 2.0, 8.0)])
    env = zonoenv.parallel_env(s)
    env.reset(seed=0)
    for _ in range(5):
        before = env.poses[0].copy()
        _, rew, term, _, infos = env.step({"robot_0": np.array(u)})
        if term["robot_0"]:
            break
    info = infos["robot_0"]
    assert info["collided"] and not info["reached"]
    (event,) = info["collisions"]
    assert event["other"] == other
    t_local = event["time"] - (env.step_count - 1) * env.tau
    ref = dynamics.flow(before, u, t_local)
    np.testing.assert_allclose(env.poses[0, :2], ref[:2], atol=1e-12)
    x, y = env.poses[0, :2]
    clearance = (
        min(x - 0.1, 10 - x - 0.1, y - 0.1, 10 - y - 0.1)
        if other == "boundary"
        else env.world.obstacle_distance(x, y) - 0.1
    )
    assert -1e-12 <= clearance < 1e-9
    assert rew["robot_0"] < -5.0  # collision penalty
    assert env.agents == []


def test_both_robots_of_a_contact_collide():
    s = box_scenario(
        [
            {"start": (4.0, 5.0, 0.0), "goal": (8, 9, 8, 9)},
            {"start": (4.5, 5.0, math.pi), "goal": (1, 2, 1, 2)},
        ]
    )
    env = zonoenv.parallel_env(s)
    env.reset(seed=0)
    go = np.array([1.0, 0.0])
    _, _, term, _, infos = env.step({"robot_0": go, "robot_1": go})
    assert term == {"robot_0": True, "robot_1": True}
    assert infos["robot_0"]["collisions"] == [{"other": "robot_1", "time": pytest.approx(0.15)}]
    assert infos["robot_1"]["collisions"] == [{"other": "robot_0", "time": pytest.approx(0.15)}]


def test_without_termination_collisions_are_only_reported():
    s = one_robot(start=(3.5, 5.0, 0.0), obstacles=[(4.0, 4.2, 2.0, 8.0)])
    env = zonoenv.parallel_env(s, terminate_on_collision=False)
    env.reset(seed=0)
    go = {"robot_0": np.array([1.0, 0.0])}
    reported = []
    for _ in range(6):
        obs, _, term, _, infos = env.step(go)
        assert not term["robot_0"]
        assert env.observation_space("robot_0").contains(obs["robot_0"])
        reported.append([e["other"] for e in infos["robot_0"]["collisions"]])
    # steps end at x = 3.8, 4.1, 4.4, ...: the disk meets the wall [4.0, 4.2] in step 2
    # (it reaches x + r = 4.0) and step 3 (it starts there), and has left it after that
    assert reported == [[], ["obstacle"], ["obstacle"], [], [], []]
    assert env.poses[0, 0] == pytest.approx(3.5 + 1.8)
    assert infos["robot_0"]["collided"]  # sticky


def test_truncation_at_max_time():
    env = zonoenv.parallel_env(one_robot(max_time=3.0))
    env.reset(seed=0)
    steps = 0
    while env.agents:
        _, _, term, trunc, _ = env.step({"robot_0": ZERO})
        steps += 1
    assert steps == 10 and trunc == {"robot_0": True} and term == {"robot_0": False}
    assert env.time == pytest.approx(3.0)
    with pytest.raises(EnvStateError):
        env.step({})


def test_truncation_at_max_cycles_and_the_attribute_is_live():
    env = zonoenv.parallel_env("paper", max_cycles=5)
    env.reset(seed=0)
    env.max_cycles = 3  # what PettingZoo's parallel_api_test does
    for k in range(3):
        _, _, _, trunc, _ = env.step(dict.fromkeys(env.agents, ZERO))
        assert all(trunc.values()) == (k == 2)
    assert env.agents == []


# ----------------------------------------------------------------------------- rewards


def test_reward_terms_and_weights():
    s = one_robot(start=(2.0, 5.0, 0.0), goal=(8.0, 9.0, 4.5, 5.5))
    env = zonoenv.parallel_env(s, progress_reward=2.0, time_penalty=0.5)
    env.reset(seed=0)
    _, rew, *_ = env.step({"robot_0": np.array([1.0, 0.0])})
    assert rew["robot_0"] == pytest.approx(2.0 * 0.3 - 0.5)
    _, rew, *_ = env.step({"robot_0": ZERO})
    assert rew["robot_0"] == pytest.approx(-0.5)
    # a robot that has not started earns nothing
    s2 = box_scenario([{"start": (2.0, 5.0, 0.0), "goal": (8, 9, 8, 9), "start_time": 1.0}])
    env2 = zonoenv.parallel_env(s2)
    env2.reset(seed=0)
    _, rew, *_ = env2.step({"robot_0": np.array([1.0, 0.0])})
    assert rew["robot_0"] == 0.0
    assert isinstance(rew["robot_0"], float)


def test_collision_penalty_weight():
    s = one_robot(start=(0.3, 5.0, math.pi))
    env = zonoenv.parallel_env(s, collision_penalty=3.0, progress_reward=0.0, time_penalty=0.0)
    env.reset(seed=0)
    _, rew, *_ = env.step({"robot_0": np.array([1.0, 0.0])})
    assert rew["robot_0"] == -3.0


# ------------------------------------------------------------------------ infos and observations


def test_infos_carry_exact_poses_and_neighbours_nearest_first():
    s = box_scenario(
        [
            {"start": (5.0, 5.0, 0.0), "goal": (8, 9, 8, 9)},
            {"start": (5.8, 5.0, 0.0), "goal": (1, 2, 8, 9)},
            {"start": (5.0, 5.5, 1.0), "goal": (1, 2, 1, 2)},
            {"start": (5.0, 7.0, 0.0), "goal": (8, 9, 1, 2)},
        ],
        sensing_radius=1.0,
    )
    env = zonoenv.parallel_env(s, k_neighbors=3)
    obs, infos = env.reset(seed=0)
    i0 = infos["robot_0"]
    assert i0["neighbors"] == ("robot_2", "robot_1")  # 0.5 m, then 0.8 m; robot_3 is 2 m away
    np.testing.assert_array_equal(i0["neighbor_poses"], env.poses[[2, 1]])
    assert i0["neighbor_poses"].dtype == np.float64 and i0["neighbor_poses"].shape == (2, 3)
    np.testing.assert_array_equal(i0["neighbor_finished"], [False, False])
    assert infos["robot_3"]["neighbors"] == ()
    assert infos["robot_3"]["neighbor_poses"].shape == (0, 3)
    np.testing.assert_array_equal(i0["pose"], env.poses[0])
    assert i0["time"] == 0.0 and i0["collisions"] == [] and i0["clipped"] is False
    # observation: neighbour 0 is robot_2 at (0, 0.5) in robot_0's frame, heading +1 rad
    o = obs["robot_0"]
    np.testing.assert_allclose(o[5:9], [0.0, 0.5, 1.0, 1.0], atol=1e-6)
    np.testing.assert_allclose(o[9:13], [0.8, 0.0, 0.0, 1.0], atol=1e-6)
    np.testing.assert_array_equal(o[13:17], 0.0)  # padding, mask 0


def test_neighbours_include_finished_robots():
    s = box_scenario(
        [
            {"start": (2.0, 5.0, 0.0), "goal": (2.2, 3.0, 4.6, 5.4)},
            {"start": (3.3, 5.0, 0.0), "goal": (8, 9, 8, 9)},
        ],
        sensing_radius=1.0,
    )
    env = zonoenv.parallel_env(s)
    env.reset(seed=0)
    env.step({"robot_0": np.array([1.0, 0.0]), "robot_1": ZERO})  # robot_0 parks at x = 2.3
    _, _, _, _, infos = env.step({"robot_1": ZERO})
    assert infos["robot_1"]["neighbors"] == ("robot_0",)
    np.testing.assert_array_equal(infos["robot_1"]["neighbor_finished"], [True])


def test_goal_in_the_robot_frame():
    s = one_robot(start=(2.0, 5.0, math.pi / 2), goal=(7.0, 9.0, 4.0, 6.0))
    env = zonoenv.parallel_env(s)
    obs, _ = env.reset(seed=0)
    # goal centre (8, 5) is 6 m to the robot's right (heading +y)
    np.testing.assert_allclose(obs["robot_0"][:5], [2.0, 5.0, math.pi / 2, 0.0, -6.0], atol=1e-6)


def test_lidar_sees_walls_obstacles_and_robots():
    s = box_scenario(
        [
            {"start": (5.0, 5.0, 0.0), "goal": (8, 9, 8, 9)},
            {"start": (5.0, 6.5, 0.0), "goal": (8, 9, 1, 2)},
        ],
        obstacles=[(7.0, 7.5, 2.0, 8.0)],
    )
    env = zonoenv.parallel_env(s, n_lidar=4, lidar_range=3.0, k_neighbors=0)
    obs, _ = env.reset(seed=0)
    lid = obs["robot_0"][5:]
    # ahead: obstacle face at x = 7 (2 m); left: robot_1's disk at 1.4 m; behind: capped
    # (wall at 5 m); right: wall at y = 0 beyond the cap
    np.testing.assert_allclose(lid, [2.0, 1.4, 3.0, 3.0], atol=1e-6)


def test_observations_stay_in_their_space_on_every_scenario():
    for name in zonoenv.scenario.available():
        for terminate in (True, False):
            env = zonoenv.parallel_env(name, terminate_on_collision=terminate, max_cycles=150)
            rng = np.random.default_rng(0)
            obs, _ = env.reset(seed=0)
            while True:
                for a, o in obs.items():
                    assert env.observation_space(a).contains(o), (name, a, o)
                    assert np.isfinite(o).all()
                if not env.agents:
                    break
                obs, *_ = env.step(random_actions(env, rng))
