"""One robot's REG/DET agent (Alg. 4) driven by hand: intend, decide, commit."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import zonoenv
from controllers import AbstractionController
from controllers.abstraction.store import ControllerCache
from controllers.coordination.cells import boxes_meet, point_boxes, swept_boxes
from controllers.coordination.decision import RobotState
from controllers.coordination.messages import Message, Neighbour
from controllers.coordination.modes import Mode

EVERYWHERE = np.array([-1e6, 1e6, -1e6, 1e6])


@pytest.fixture(scope="module")
def policy(tmp_path_factory):
    env = zonoenv.parallel_env("circle_swap:n=4")
    env.reset(seed=0)
    policy = AbstractionController(cache=ControllerCache(tmp_path_factory.mktemp("c")))
    policy.reset(env, seed=0)
    return env, policy


@pytest.fixture
def agent(policy):
    """A fresh copy of robot 0's agent (its plan and search shared, its memory new)."""
    _, pol = policy
    base = pol.agents["robot_0"]
    return dataclasses.replace(base, cache=type(base.cache)(), holds=())


def start(env, i=0) -> np.ndarray:
    return np.asarray(env.scenario.robots[i].start, dtype=float)


FAR = np.array([1e5, 1e5 + 1, 1e5, 1e5 + 1])  # a box far from the map


def higher(agent, name: str, swept_box, at, **asks) -> Neighbour:
    """A higher-priority neighbour at ``at`` whose current box is far away, every swept
    box ``swept_box``; ``asks``: its ``wanted`` and ``push`` (a make-way request)."""
    n = agent.horizon
    msg = Message(
        sender=name,
        priority=(0, -1),
        cells=np.zeros((n + 1, 2), np.int64),
        states=np.zeros((n + 1, 3)),
        route_cells=frozenset(),
        final=True,
        radius=0.2,
        sagitta=0.0,
        swept=np.tile(swept_box, (n, 1)),
        box0=FAR,
        **asks,
    )
    return Neighbour(name, msg, np.asarray(at, dtype=float), 0.2, higher=True)


def wall(agent, name="robot_1") -> Neighbour:
    """A higher-priority neighbour whose every swept box covers the whole map, and whose
    current cell is far away: no motion and no standing still avoids it."""
    return higher(agent, name, EVERYWHERE, [50.0, 50.0, 0.0])


def memory(agent) -> tuple:
    return (
        agent.mode,
        agent.stage,
        None if agent.local is None else agent.local.tobytes(),
        agent.hold,
        id(agent.prediction),
        agent.blockers,
        tuple(agent.conflicts),
        agent.push,
    )


def test_alone_it_follows_the_offline_controller(policy, agent):
    env, _ = policy
    x = start(env)
    state = RobotState(x, 0, 0.0, active=True)
    pred = agent.intend(state)
    assert agent.pose is not None and np.array_equal(agent.pose, x)
    assert agent.prediction is pred
    before = memory(agent)
    decision = agent.decide(state, pred, [])
    assert memory(agent) == before, "decide must not change the agent"
    u, _ = agent.plan.control(x, agent.stage)
    assert decision.mode is Mode.REG and not decision.searched and decision.events == ()
    np.testing.assert_array_equal(decision.action, u)
    agent.commit(decision)
    assert agent.mode is Mode.REG and agent.prediction is decision.prediction
    np.testing.assert_array_equal(agent.next_pose, decision.prediction.states[1])


def test_before_its_start_time_it_is_idle_and_standing(policy, agent):
    env, _ = policy
    state = RobotState(start(env), 0, 0.0, active=False)
    decision = agent.decide(state, agent.intend(state), [wall(agent)])
    assert decision.mode is Mode.IDLE and not decision.searched
    np.testing.assert_array_equal(decision.action, np.zeros(2))
    # it stands this step (the prediction waits one step, then drives on)
    states = decision.prediction.states
    np.testing.assert_array_equal(states[1, :2], states[0, :2])
    agent.commit(decision)
    assert decision.blockers == () and decision.hold is None  # idle: it waits for no one
    assert agent.message(final=True).standing


def test_no_plan_stops_as_a_static_obstacle_then_resumes(policy, agent):
    """Alg. 4, lines 11-13 and back: STOP (v = w = 0), no new event while stopped, and
    ``resume`` then REG once the neighbour has gone."""
    env, _ = policy
    x = start(env)
    state = RobotState(x, 0, 0.0, active=True)
    decision = agent.decide(state, agent.intend(state), [wall(agent)])
    assert decision.mode is Mode.STOP and decision.searched
    assert [e.kind for e in decision.events] == ["detect", "stop"]
    assert decision.events[0].neighbour == "robot_1" and decision.conflicts == ["robot_1"]
    np.testing.assert_array_equal(decision.action, np.zeros(2))
    agent.commit(decision)
    assert agent.message(final=True).standing
    again = agent.decide(state, agent.intend(state), [wall(agent)])
    assert again.mode is Mode.STOP and again.events == ()
    agent.commit(again)
    free = agent.decide(state, agent.intend(state), [])
    assert free.mode is Mode.REG and [e.kind for e in free.events] == ["resume"]


def test_a_blocked_path_is_replanned_around_the_neighbour(policy, agent):
    """A higher-priority robot standing where REG would be at the horizon: the decided
    path's swept boxes (vector form, an independent computation) avoid its box."""
    env, _ = policy
    x = start(env)
    state = RobotState(x, 0, 0.0, active=True)
    reg = agent.intend(state)
    n = agent.horizon
    q = reg.cells[n]
    assert np.abs(q - reg.cells[0]).max() > 2 * agent.half[0]  # not at close range
    box = point_boxes(q, agent.half)
    msg = Message(
        sender="robot_1",
        priority=(0, -1),
        cells=np.tile(q, (n + 1, 1)),
        states=np.tile(reg.states[n], (n + 1, 1)),
        route_cells=frozenset(),
        final=True,
        radius=0.2,
        sagitta=0.0,
        stationary=True,
        standing=True,
        swept=np.tile(box, (n, 1)),
        box0=box,
    )
    nb = Neighbour("robot_1", msg, reg.states[n], 0.2, higher=True)
    decision = agent.decide(state, reg, [nb])
    assert decision.searched and decision.conflicts == ["robot_1"]
    assert decision.mode in (Mode.DET, Mode.WAIT)  # problem (11) has a solution here
    assert decision.events[0].kind == "detect"
    mine = swept_boxes(decision.prediction.cells, agent.half)
    assert not boxes_meet(mine, np.tile(box, (n, 1))).any()
    assert agent.plan.cost_to_go(decision.prediction.states[-1], agent.stage) is not None
    assert decision.local is not None and len(decision.local) == n - 1


def test_modes_are_the_logged_strings():
    assert [m.value for m in Mode] == [
        "REG",
        "DET",
        "STOP",
        "WAIT",
        "SEPARATE",
        "IDLE",
        "NOPLAN",
    ]
    assert Mode("DET") is Mode.DET and Mode.DET == "DET" and str(Mode.DET) == "DET"
    assert {m for m in Mode if m.standing} == {Mode.STOP, Mode.WAIT, Mode.IDLE}
    assert not Mode.REG.searching and Mode.SEPARATE.searching


def asker(agent, name="robot_1") -> Neighbour:
    """A higher-priority neighbour far away (no conflict, in no wanted path) that asks
    ``agent`` to make way for a path through the whole map."""
    wanted = np.tile(EVERYWHERE, (agent.horizon, 1))
    return higher(agent, name, FAR, [1e5, 1e5, 0.0], wanted=wanted, push=frozenset({agent.name}))


@pytest.mark.parametrize("first", [0.0, 0.3])
def test_a_robot_standing_on_a_make_way_plan_waits_for_its_askers(policy, agent, monkeypatch,
                                                                 first):  # fmt: skip
    """A make-way plan that waits first keeps the robot in place: it waits for the robots
    that asked (its blockers, the wait-for graph's edges), or nobody sees the standstill
    (``doorways:n_robots=10``, bench seed 3119, episode 5: the same such plan 351 times).
    A make-way plan that moves now is no wait."""
    import controllers.coordination.agent as agent_module
    from controllers.coordination.decision import Move
    from controllers.coordination.det_mode import predict_from

    def plan_that_waits_first(ag, pred, cons, asks, events):
        prefix = np.array([[first, 0.0]])
        new = predict_from(ag, pred, prefix=prefix)
        return Move(Mode.DET, new.inputs[0], new, None)

    monkeypatch.setattr(agent_module, "make_way", plan_that_waits_first)
    env, _ = policy
    state = RobotState(start(env), 0, 0.0, active=True)
    decision = agent.decide(state, agent.intend(state), [asker(agent)])
    assert decision.mode is Mode.DET and decision.conflicts == []
    if first == 0.0:
        assert decision.blockers == ("robot_1",)
    else:
        assert decision.blockers == ()
