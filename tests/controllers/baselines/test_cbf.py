"""CBFController and its exact two-variable QP solver."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import zonoenv
from controllers.base import run_episode
from controllers.baselines import CBFController, GoToGoal
from controllers.baselines.qp import box_rows, solve_qp2, solve_qp2_enumerate
from zonoenv.scenario import Region, RobotSpec, Scenario


def _head_on(gap: float = 5.0) -> Scenario:
    """Two robots on one line, each to the other's start, nothing else in the way."""
    y = 1.5
    return Scenario(
        name="head_on",
        tau=0.3,
        max_time=30.0,
        sensing_radius=1.5,
        bounds=((0.0, gap + 2.0), (0.0, 3.0)),
        robots=(
            RobotSpec(start=(1.0, y, 0.0), goal=Region.box(gap + 0.7, gap + 1.3, y - 0.3, y + 0.3)),
            RobotSpec(start=(gap + 1.0, y, np.pi), goal=Region.box(0.7, 1.3, y - 0.3, y + 0.3)),
        ),
    )


def _flags(env) -> tuple[np.ndarray, np.ndarray]:
    """Per robot: reached its goal, collided (from the env's global state)."""
    state = env.state().reshape(-1, 8)
    return state[:, 6] > 0, state[:, 7] > 0


def test_gotogoal_collides_head_on() -> None:
    env = zonoenv.parallel_env(_head_on())
    run_episode(env, GoToGoal(), seed=0)
    assert _flags(env)[1].all()


@pytest.mark.parametrize("keep_right", [0.0, 1.5])
def test_cbf_keeps_head_on_pair_apart(keep_right: float) -> None:
    """Apart at every step, with or without keep-right; with it they also pass each other."""
    env = zonoenv.parallel_env(_head_on())
    policy = CBFController(keep_right=keep_right)
    observations, infos = env.reset(seed=0)
    policy.reset(env, 0)
    poses = [env.poses.copy()]
    while env.agents:
        act = policy.act(observations, infos)
        # The applied inputs satisfy every barrier row of the QP (where it was feasible).
        agents = policy.nominal.live(observations)
        rows, pose, _ = policy.nominal.gather(agents, infos)
        a, c, _ = policy.constraints(rows, pose, agents, infos)
        u = np.array([act[ag] for ag in agents])
        slack = np.einsum("mkd,md->mk", a, u) - c
        assert np.all(slack[policy.last_feasible] >= -1e-7)
        observations, _, _, _, infos = env.step(act)
        poses.append(env.poses.copy())
    gaps = np.linalg.norm(np.diff(np.asarray(poses)[:, :, :2], axis=1)[:, 0], axis=1)
    reached, collided = _flags(env)
    assert not collided.any(), "a robot collided"
    assert gaps.min() > 0.2
    if keep_right:
        assert reached.all()
    assert policy.infeasible.sum() == 0


SCENARIOS = [
    "paper",
    "crossing",
    "circle_swap",
    pytest.param("corridor_swap", marks=pytest.mark.slow),  # deadlocks: runs to max_time
    pytest.param("scots_vehicle", marks=pytest.mark.slow),
    pytest.param("random:n_robots=10,seed=2", marks=pytest.mark.slow),
]


@pytest.mark.parametrize("name", SCENARIOS)
def test_full_episode_on_every_shipped_scenario(name: str) -> None:
    env = zonoenv.parallel_env(name, start_noise=0.05, start_time_jitter=0.5)
    observations, infos = env.reset(seed=1)
    policy = CBFController()
    policy.reset(env, 1)
    while env.agents:
        act = policy.act(observations, infos)
        assert set(act) == set(env.agents)
        for agent, u in act.items():
            assert env.action_space(agent).contains(u.astype(np.float32))
        observations, _, _, _, infos = env.step(act)
    assert policy.interventions.sum() > 0


@pytest.mark.parametrize("name", ["crossing", "circle_swap"])
def test_collides_much_less_than_gotogoal(name: str) -> None:
    counts = {}
    for policy in (GoToGoal(), CBFController()):
        env = zonoenv.parallel_env(name, start_noise=0.05)
        run_episode(env, policy, seed=0)
        counts[type(policy).__name__] = int(_flags(env)[1].sum())
    assert counts["GoToGoal"] >= 4
    assert counts["CBFController"] == 0


def test_infeasible_qp_takes_the_safest_input_and_is_counted() -> None:
    """Robots 0.1 m apart face to face: the pair barrier is already negative."""
    s = _head_on()
    r0, r1 = s.robots
    s = s.replace(robots=(r0, RobotSpec(start=(1.3, 1.5, np.pi), goal=r1.goal)))
    env = zonoenv.parallel_env(s)
    observations, infos = env.reset(seed=0)
    policy = CBFController()
    policy.reset(env, 0)
    nominal = GoToGoal()
    nominal.reset(env, 0)
    assert all(u[0] > 0 for u in nominal.act(observations, infos).values())
    act = policy.act(observations, infos)
    assert not policy.last_feasible.any()
    assert np.all(policy.infeasible == 1)
    assert act["robot_0"][0] == 0.0 and act["robot_1"][0] == 0.0  # no forward motion


@pytest.mark.parametrize(
    "kwargs", [{"offset": 0.0}, {"gamma": -1.0}, {"margin": -0.1}, {"max_edges": 1.5}]
)
def test_bad_arguments_raise(kwargs: dict) -> None:
    with pytest.raises(ValueError, match="CBFController"):
        CBFController(**kwargs)


def test_gamma_tau_above_one_raises_at_reset() -> None:
    with pytest.raises(ValueError, match="gamma \\* tau"):
        CBFController(gamma=5.0).reset(zonoenv.parallel_env("crossing"))


# ---------------------------------------------------------------------- the QP solver


def _problem(data: st.DataObject, m: int) -> tuple[np.ndarray, ...]:
    floats = st.floats(-2.0, 2.0, allow_nan=False)
    u0 = np.array(data.draw(st.lists(floats, min_size=2, max_size=2)))
    a = np.array(data.draw(st.lists(floats, min_size=2 * m, max_size=2 * m))).reshape(m, 2)
    c = np.array(data.draw(st.lists(floats, min_size=m, max_size=m)))
    w = np.array(data.draw(st.lists(st.floats(0.01, 10.0), min_size=2, max_size=2)))
    return u0, a, c, w


def test_short_rows_are_the_half_planes_they_state() -> None:
    """Rows far shorter than the box rows, which quadprog's absolute tolerances misread
    (found by the property test below): 1e-7 u_0 >= 0 is u_0 >= 0; 1e-300 u_1 >= 1e-300
    is u_1 >= 1; 1e-308 u_1 >= 1 is beyond every float, so infeasible in the box."""
    ab, cb = box_rows([[-1.0, -1.0]], [[1.0, 1.0]])
    cases = [
        ([1e-7, 0.0], 0.0, (-1.0, 0.0), True, (0.0, 0.0)),
        ([0.0, 1e-300], 1e-300, (0.0, 0.0), True, (0.0, 1.0)),
        ([0.0, 1.1125369292536007e-308], 1.0, (0.0, 0.0), False, (0.0, 0.0)),
        ([2.2250738585e-313, 0.0], 1.0, (0.0, 0.0), False, (0.0, 0.0)),
    ]
    for row, rhs, target, feasible, expected in cases:
        a = np.concatenate([ab[0], [row]])[None]
        c = np.concatenate([cb[0], [rhs]])[None]
        u, ok = solve_qp2(np.array([target]), a, c)
        assert ok[0] == feasible, (row, rhs)
        assert np.allclose(u[0], expected, atol=1e-9), (row, rhs, u)


@given(data=st.data(), m=st.integers(1, 6))
def test_qp_solution_is_feasible_and_optimal(data: st.DataObject, m: int) -> None:
    u0, a, c, w = _problem(data, m)
    ab, cb = box_rows([[-1.0, -1.0]], [[1.0, 1.0]])
    a_all = np.concatenate([ab[0], a])
    c_all = np.concatenate([cb[0], c])
    u, ok = solve_qp2(u0[None], a_all[None], c_all[None], w)
    rng = np.random.default_rng(0)
    samples = rng.uniform(-1.0, 1.0, (4000, 2))
    inside = np.all(samples @ a_all.T >= c_all, axis=1)
    if not ok[0]:
        assert not inside.any(), "a feasible point exists but the solver said infeasible"
        return
    assert np.all(a_all @ u[0] >= c_all - 1e-6)
    cost = np.sum(w * (u[0] - u0) ** 2)
    if inside.any():
        assert cost <= np.min(np.sum(w * (samples[inside] - u0) ** 2, axis=1)) + 1e-9
    # KKT: the cost gradient W (u - u0) is a non-negative mix of the active rows (read
    # as unit normals: a row 1e-300 u_1 >= 1e-300 is the half-plane u_1 >= 1).
    norm = np.hypot(a_all[:, 0], a_all[:, 1])  # no underflow, unlike sqrt(x^2 + y^2)
    real = norm > 0.0
    with np.errstate(over="ignore"):  # a bound beyond the floats: no row is active there
        a_all = np.where(real[:, None], a_all / np.where(real, norm, 1.0)[:, None], 0.0)
        c_all = np.where(real, c_all / np.where(real, norm, 1.0), c_all)
    active = real & (np.abs(a_all @ u[0] - c_all) < 1e-7 * (1.0 + np.abs(c_all)))
    grad = w * (u[0] - u0)
    if not active.any():
        assert np.allclose(grad, 0.0, atol=1e-9)
    elif active.sum() <= 2 and np.linalg.matrix_rank(a_all[active]) == active.sum():
        lam = np.linalg.lstsq(a_all[active].T, grad, rcond=None)[0]
        assert np.allclose(a_all[active].T @ lam, grad, atol=1e-6)
        assert np.all(lam >= -1e-6)


@given(seed=st.integers(0, 2**32 - 1), m=st.integers(1, 8), b=st.integers(1, 6))
def test_quadprog_equals_the_exact_enumeration(seed: int, m: int, b: int) -> None:
    # generic random problems (no exact degeneracy): the same feasibility, the same minimiser
    rng = np.random.default_rng(seed)
    u0 = rng.normal(size=(b, 2))
    ab, cb = box_rows(np.full((b, 2), -1.0), np.full((b, 2), 1.0))
    a = np.concatenate([ab, rng.normal(size=(b, m, 2))], axis=1)
    c = np.concatenate([cb, rng.normal(size=(b, m)) - 0.5], axis=1)
    w = rng.uniform(0.05, 5.0, size=2)
    u, ok = solve_qp2(u0, a, c, w)
    ref, ref_ok = solve_qp2_enumerate(u0, a, c, w)
    assert np.array_equal(ok, ref_ok)
    np.testing.assert_allclose(u[ok], ref[ok], atol=1e-8)
    np.testing.assert_array_equal(u[~ok], u0[~ok])


@pytest.mark.parametrize("solve", [solve_qp2, solve_qp2_enumerate])
def test_qp_known_solutions(solve) -> None:
    solve_qp2 = solve
    # min |u - (1, 1)|^2 s.t. u_0 + u_1 <= 1: the projection (0.5, 0.5).
    u, ok = solve_qp2([[1.0, 1.0]], [[[-1.0, -1.0]]], [[-1.0]])
    assert ok[0] and np.allclose(u, [[0.5, 0.5]])
    # Contradictory rows u_0 >= 1 and u_0 <= 0: infeasible, target returned.
    u, ok = solve_qp2([[3.0, 4.0]], [[[1.0, 0.0], [-1.0, 0.0]]], [[1.0, 0.0]])
    assert not ok[0] and np.allclose(u, [[3.0, 4.0]])
    # Padding rows (zero, c <= 0) change nothing; a zero row with c > 0 is infeasible.
    u, ok = solve_qp2([[0.2, 0.3]], [[[0.0, 0.0]]], [[-1.0]])
    assert ok[0] and np.allclose(u, [[0.2, 0.3]])
    u, ok = solve_qp2([[0.2, 0.3]], [[[0.0, 0.0]]], [[1.0]])
    assert not ok[0]
    # The weight decides which variable moves: a cheap omega takes the correction.
    u, _ = solve_qp2([[1.0, 0.0]], [[[-1.0, -1.0]]], [[-0.5]], weight=[1.0, 0.01])
    assert u[0, 0] > 0.95 and u[0, 1] < -0.4


def test_qp_batch_equals_single_solves() -> None:
    rng = np.random.default_rng(5)
    u0 = rng.normal(size=(20, 2))
    a = rng.normal(size=(20, 5, 2))
    c = rng.normal(size=(20, 5)) - 1.0
    u, ok = solve_qp2(u0, a, c, [1.0, 0.3])
    for k in range(20):
        uk, okk = solve_qp2(u0[k : k + 1], a[k : k + 1], c[k : k + 1], [1.0, 0.3])
        assert okk[0] == ok[k] and np.allclose(uk[0], u[k])


@pytest.mark.parametrize(
    ("target", "a", "c", "w"),
    [
        (np.zeros(2), np.zeros((1, 1, 2)), np.zeros((1, 1)), (1.0, 1.0)),
        (np.zeros((1, 2)), np.zeros((1, 1, 3)), np.zeros((1, 1)), (1.0, 1.0)),
        (np.zeros((1, 2)), np.zeros((1, 1, 2)), np.zeros((1, 2)), (1.0, 1.0)),
        (np.zeros((1, 2)), np.zeros((1, 1, 2)), np.zeros((1, 1)), (1.0, 0.0)),
        (np.full((1, 2), np.nan), np.zeros((1, 1, 2)), np.zeros((1, 1)), (1.0, 1.0)),
    ],
)
def test_qp_bad_input_raises(target, a, c, w) -> None:
    for solve in (solve_qp2, solve_qp2_enumerate):
        with pytest.raises(ValueError, match=solve.__name__):
            solve(target, a, c, w)


def test_episode_stats_report_the_filter_counts() -> None:
    env = zonoenv.parallel_env("crossing")
    policy = CBFController()
    run_episode(env, policy, seed=0)
    stats = policy.episode_stats()
    assert stats["interventions"] == int(policy.interventions.sum()) > 0
    assert stats["infeasible_steps"] == int(policy.infeasible.sum())


def test_default_gamma_follows_tau() -> None:
    policy = CBFController()
    policy.reset(zonoenv.parallel_env("crossing"))
    assert policy.gamma * policy.tau == pytest.approx(0.6)
