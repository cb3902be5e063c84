"""The vector env against ``num_envs`` separate ParallelEnvs, bit for bit, with autoresets."""

from __future__ import annotations

import numpy as np
import pytest

import zonoenv
from zonoenv.errors import ActionError, EnvStateError, OptionError
from zonoenv.vector import vector_env
from zonoenv.vector_layouts import seeded

_SEED_HIGH = 2**31 - 1


def _index(agent: str) -> int:
    return int(agent.rsplit("_", 1)[1])


class _Reference:
    """``num_envs`` ParallelEnvs driven like the vector env's copies (the oracle)."""

    def __init__(self, specs: list[str], seed: int, generator: np.ndarray, **options):
        self.specs, self.options, self.generator = specs, options, generator
        num_envs = len(specs)
        self.rngs = [np.random.default_rng(seed + c) for c in range(num_envs)]
        self.envs: list = [None] * num_envs
        self.first = [self._start(c, seed + c) for c in range(num_envs)]

    def _start(self, c: int, seed: int | None) -> dict:
        if self.generator[c]:  # a new layout and episode seed per reset, from the copy's stream
            layout, episode = (int(x) for x in self.rngs[c].integers(0, _SEED_HIGH, 2))
            self.envs[c] = zonoenv.parallel_env(seeded(self.specs[c], layout), **self.options)
            return self.envs[c].reset(seed=episode)[0]
        if self.envs[c] is None:
            self.envs[c] = zonoenv.parallel_env(self.specs[c], **self.options)
            return self.envs[c].reset(seed=seed)[0]
        return self.envs[c].reset()[0]


def _assert_rows(expected: dict, got: np.ndarray, mask: np.ndarray, what: str) -> None:
    rows = sorted(_index(a) for a in expected)
    assert rows == np.flatnonzero(mask).tolist(), what
    for a, value in expected.items():
        assert np.array_equal(np.asarray(value), got[_index(a)]), (what, a)


def _run_against_parallel_envs(
    scenario: str | list[str], num_envs: int, steps: int, direct: bool = False, **options
) -> int:
    """Step the vector env and its oracle alike; ``direct``: the oracle of a generator copy is
    the ParallelEnv of the generator spec itself (a new layout per reset), not the reference's
    re-made seeded envs."""
    seed = 11
    venv = vector_env(scenario, num_envs, **options)
    specs = [scenario] * num_envs if isinstance(scenario, str) else scenario
    generator = np.zeros(num_envs, bool) if direct else venv.layouts.generator
    ref = _Reference(specs, seed, generator, **options)
    obs, info = venv.reset(seed=seed)
    for c in range(num_envs):
        _assert_rows(ref.first[c], obs[c], info["mask"][c], f"reset {c}")
    low, high = venv.single_action_space.low, venv.single_action_space.high
    rng = np.random.default_rng(0)
    pending = [False] * num_envs
    resets = 0
    for k in range(steps):
        # random in-bounds actions, some slightly beyond (float32 rounding of a bound)
        u = rng.uniform(low, high, size=(num_envs, *low.shape)).astype(np.float32)
        obs, rew, term, trunc, info = venv.step(u)
        for c in range(num_envs):
            what = f"step {k} copy {c}"
            if pending[c]:
                first = ref._start(c, None)
                assert info["autoreset"][c], what
                _assert_rows(first, obs[c], info["mask"][c], what)
                assert not rew[c].any() and not term[c].any() and not trunc[c].any()
                pending[c], resets = False, resets + 1
                continue
            env = ref.envs[c]
            o, r, te, tr, inf = env.step({a: u[c, _index(a)] for a in env.agents})
            _assert_rows(o, obs[c], info["mask"][c], what)
            for a in o:
                i = _index(a)
                assert r[a] == rew[c, i] and te[a] == term[c, i] and tr[a] == trunc[c, i], what
                assert np.array_equal(inf[a]["pose"], info["pose"][c, i]), what
                assert inf[a]["reached"] == info["reached"][c, i], what
                assert inf[a]["collided"] == info["collided"][c, i], what
                assert len(inf[a]["collisions"]) == info["contacts"][c, i], what
            live = sorted(_index(a) for a in env.agents)
            assert live == np.flatnonzero(info["live"][c]).tolist(), what
            assert not rew[c][~info["mask"][c]].any() and not obs[c][~info["mask"][c]].any()
            pending[c] = not env.agents
    return resets


CASES = [
    ("paper", {"max_cycles": 60}),
    ("crossing", {"start_noise": 0.1, "start_time_jitter": 1.0}),
    ("random:n_robots=10", {"max_cycles": 50}),
]


@pytest.mark.parametrize(("scenario", "options"), CASES)
def test_vector_env_equals_separate_parallel_envs(scenario: str, options: dict) -> None:
    assert _run_against_parallel_envs(scenario, 4, 200, **options) > 0  # autoresets happened


@pytest.mark.slow
@pytest.mark.parametrize(("scenario", "options"), CASES)
def test_vector_env_equals_separate_parallel_envs_1000_steps(scenario: str, options: dict) -> None:
    assert _run_against_parallel_envs(scenario, 6, 1000, **options) > 5


@pytest.mark.parametrize("scenario", ["random:n_robots=6", "maze:n_robots=4"])
def test_a_generator_parallel_env_draws_the_layouts_of_the_vector_env(scenario: str) -> None:
    # parallel_env(spec).reset(seed=s + c), then reset() per episode, is the vector env's copy c
    assert venv_layouts_are_generators(scenario)
    assert _run_against_parallel_envs(scenario, 3, 90, direct=True, max_cycles=25) >= 6


def venv_layouts_are_generators(scenario: str) -> bool:
    return bool(vector_env(scenario, 2).layouts.generator.all())


def test_no_termination_on_collision_matches_too() -> None:
    assert _run_against_parallel_envs("paper", 3, 150, terminate_on_collision=False, max_cycles=40)


def test_heterogeneous_generator_copies_match_too() -> None:
    specs = ["random:n_robots=4", "paper", "random:n_robots=7,n_obstacles=3", "crossing"]
    assert _run_against_parallel_envs(specs, 4, 150, max_cycles=30) > 0


def test_heterogeneous_copies_are_padded() -> None:
    names = ["paper", "crossing", "corridor_swap"]
    venv = vector_env(names, 3, max_cycles=30)
    counts = [zonoenv.parallel_env(n).max_num_agents for n in names]
    assert venv.max_robots == max(counts)
    obs, info = venv.reset(seed=0)
    assert obs.shape == (3, max(counts), venv.obs_dim)
    for c, n in enumerate(counts):
        assert info["n_robots"][c] == n
        assert info["mask"][c, :n].all() and not info["mask"][c, n:].any()
        assert not obs[c, n:].any() and not info["pose"][c, n:].any()
    u = np.zeros((3, max(counts), 2))
    u[:, :, :] = np.nan  # padding and finished robots are never read
    for c, n in enumerate(counts):
        u[c, :n] = 0.0
    obs, rew, _, _, info = venv.step(u)
    for c, n in enumerate(counts):
        assert not info["mask"][c, n:].any() and not obs[c, n:].any() and not rew[c, n:].any()


def test_bad_actions_raise_and_leave_the_state_unchanged() -> None:
    venv = vector_env("paper", 3)
    venv.reset(seed=0)
    good = np.zeros((3, 3, 2))
    venv.step(good)
    before = {k: getattr(venv.a, k).copy() for k in ("poses", "dist", "step_count", "live")}
    bad = good.copy()
    bad[1, 2, 0] = 5.0
    with pytest.raises(ActionError, match=r"copy 1 robot_2: action\[0\] \(v\) = 5.0 is outside"):
        venv.step(bad)
    bad = good.copy()
    bad[2, 0, 1] = np.nan
    with pytest.raises(ActionError, match=r"copy 2 robot_0: action\[1\] \(omega\) must be finite"):
        venv.step(bad)
    with pytest.raises(ActionError, match="shape"):
        venv.step(np.zeros((3, 2, 2)))
    with pytest.raises(ActionError, match="numeric"):
        venv.step(np.zeros((3, 3, 2), dtype=bool))
    with pytest.raises(ActionError, match="numeric"):
        venv.step("fast")
    with pytest.raises(ActionError, match="numeric"):
        venv.step([[["a", 1]] * 3] * 3)
    for k, v in before.items():
        assert np.array_equal(getattr(venv.a, k), v), k
    clipping = vector_env("paper", 3, clip_actions=True)
    clipping.reset(seed=0)
    bad = good.copy()
    bad[1, 0, 0] = 5.0
    info = clipping.step(bad)[4]
    assert info["clipped"][1, 0] and info["clipped"].sum() == 1


def test_state_errors_and_disabled_autoreset() -> None:
    venv = vector_env("paper", 2, max_cycles=2, autoreset_mode="disabled")
    with pytest.raises(EnvStateError):
        venv.step(np.zeros((2, 3, 2)))
    venv.reset(seed=0)
    venv.step(np.zeros((2, 3, 2)))
    trunc = venv.step(np.zeros((2, 3, 2)))[3]
    assert trunc[:, 0].all()
    with pytest.raises(EnvStateError, match="done"):
        venv.step(np.zeros((2, 3, 2)))
    _, info = venv.reset(options={"reset_mask": np.array([True, False])})
    assert info["mask"][0, 0] and not info["mask"][1].any()
    with pytest.raises(OptionError, match="num_envs must be a positive integer, got 0"):
        vector_env("paper", 0)
    with pytest.raises(OptionError, match=r"autoreset_mode .* got 'same_step'"):
        vector_env("paper", 2, autoreset_mode="same_step")
    with pytest.raises(OptionError, match="max_robots=2 < a copy's 3 robots"):
        vector_env("paper", 2, max_robots=2)
    with pytest.raises(TypeError):
        vector_env("paper", 2, no_such_option=1)


def test_gymnasium_vector_api() -> None:
    from gymnasium.vector import AutoresetMode, VectorEnv

    venv = vector_env("crossing", 5)
    assert isinstance(venv, VectorEnv)
    assert venv.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    obs, _ = venv.reset(seed=3)
    assert venv.observation_space.contains(obs)
    u = venv.action_space.sample()
    assert u.shape == (5, 4, 2)
    obs, rew, term, trunc, info = venv.step(u)
    assert obs.shape == (5, 4, venv.obs_dim) and obs.dtype == np.float32
    assert rew.shape == term.shape == trunc.shape == (5, 4)
    assert info["pose"].shape == (5, 4, 3) and info["neighbor_index"].shape == (5, 4, 4)


def test_state_memory_is_linear_in_num_envs() -> None:
    def state_bytes(num_envs: int) -> int:
        a = vector_env("paper", num_envs).a
        return sum(v.nbytes for v in vars(a).values() if isinstance(v, np.ndarray))

    one = state_bytes(1)
    assert state_bytes(64) == 64 * one and state_bytes(300) == 300 * one


def test_per_copy_seeds_and_partial_resets() -> None:
    venv = vector_env("crossing", 3, start_noise=0.2)
    obs, _ = venv.reset(seed=[5, None, 7])
    ref = zonoenv.parallel_env("crossing", start_noise=0.2)
    for c, s in ((0, 5), (2, 7)):
        first = ref.reset(seed=s)[0]
        assert all(np.array_equal(first[a], obs[c, _index(a)]) for a in first)
    again, info = venv.reset(seed=[5, 6, 7], options={"reset_mask": np.array([True, False, True])})
    assert np.array_equal(again[0], obs[0]) and not info["mask"][1].any()
    with pytest.raises(OptionError, match="reset_mask"):
        venv.reset(options={"reset_mask": [1, 0, 1]})
    with pytest.raises(OptionError, match="seeds"):
        venv.reset(seed=[1, 2])


def test_pickled_vector_env_continues_identically() -> None:
    import pickle

    venv = vector_env(["paper", "random:n_robots=4"], 2, start_noise=0.1, max_cycles=25)
    venv.reset(seed=0)
    low, high = venv.single_action_space.low, venv.single_action_space.high
    rng = np.random.default_rng(0)
    for _ in range(20):
        venv.step(rng.uniform(low, high, (2, *low.shape)))
    twin = pickle.loads(pickle.dumps(venv))
    for _ in range(80):  # through autoresets (new layouts from the pickled streams)
        u = rng.uniform(low, high, (2, *low.shape))
        a, b = venv.step(u), twin.step(u)
        assert all(np.array_equal(x, y) for x, y in zip(a[:4], b[:4], strict=True))
