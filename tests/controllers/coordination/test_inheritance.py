"""Priority inheritance (make way): who is asked, what the asked robot must avoid."""

from __future__ import annotations

import numpy as np
import pytest

from controllers.coordination.agent import Neighbour
from controllers.coordination.inheritance import make_way_constraints, push_targets, pushers
from controllers.coordination.messages import Message
from controllers.coordination.search import Capsules, Constraints

N = 3
HALF = 4.0  # eps in grid units


def box(i: float, j: float) -> np.ndarray:
    return np.array([i - HALF, i + HALF, j - HALF, j + HALF])


def message(name: str, cell: tuple[int, int], wanted=None, push=()) -> Message:
    cells = np.tile(np.asarray(cell), (N + 1, 1))
    states = np.zeros((N + 1, 3))
    return Message(
        sender=name,
        priority=(0, int(name[-1])),
        cells=cells,
        states=states,
        route_cells=frozenset({0}),
        final=True,
        radius=0.1,
        sagitta=0.017,
        swept=np.tile(box(*cell), (N, 1)),
        box0=box(*cell),
        wanted=wanted,
        push=frozenset(push),
    )


def nb(msg: Message | None, higher: bool, name: str | None = None) -> Neighbour:
    return Neighbour(name or msg.sender, msg, np.zeros(3), 0.1, higher=higher)


# a path along x from cell (0, 0) to (30, 0): swept boxes of three steps
WANTED = np.array([[-4, 14, -4, 4], [6, 24, -4, 4], [16, 34, -4, 4]], dtype=np.float64)


def test_only_lower_acting_robots_in_the_wanted_path_are_asked():
    ahead = nb(message("robot_5", (20, 2)), higher=False)  # in the way, lower
    aside = nb(message("robot_6", (20, 30)), higher=False)  # lower, out of the way
    boss = nb(message("robot_1", (10, 0)), higher=True)  # in the way but decides first
    parked = nb(None, higher=True, name="robot_7")  # no longer acts: cannot move
    assert push_targets(WANTED, [ahead, aside, boss, parked]) == frozenset({"robot_5"})
    assert push_targets(np.zeros((0, 4)), [ahead]) == frozenset()


def test_touching_boxes_count_as_in_the_way():
    edge = nb(message("robot_5", (38, 0)), higher=False)  # box from 34: touches the last
    assert push_targets(WANTED, [edge]) == frozenset({"robot_5"})
    off = nb(message("robot_5", (38.5, 0)), higher=False)
    assert push_targets(WANTED, [off]) == frozenset()


def test_requests_are_read_only_from_higher_final_messages_naming_us():
    ask = message("robot_1", (0, 0), wanted=WANTED, push={"robot_5"})
    other = message("robot_2", (0, 9), wanted=WANTED, push={"robot_6"})
    no_path = message("robot_3", (0, 9), wanted=None, push={"robot_5"})
    got = pushers("robot_5", [nb(ask, True), nb(other, True), nb(no_path, True)])
    assert got == [ask]
    assert pushers("robot_5", [nb(ask, higher=False)]) == []  # a lower robot cannot ask


@pytest.mark.parametrize("with_caps", [False, True])
def test_make_way_adds_the_wanted_path_to_the_last_step_only(with_caps):
    base = [np.array([box(50, 50)]), np.zeros((0, 4)), np.array([box(70, 70)])]
    caps = Capsules(segments=np.zeros((N, 1, 2, 2)), radius=np.array([0.1])) if with_caps else None
    cons = Constraints(boxes=base, capsules=caps, own_radius=0.117)
    ask = message("robot_1", (0, 0), wanted=WANTED, push={"robot_5"})
    out = make_way_constraints(cons, [ask], N)
    assert np.array_equal(out.boxes[0], base[0]) and np.array_equal(out.boxes[1], base[1])
    assert len(out.boxes[2]) == 1 + len(WANTED)
    assert np.array_equal(out.boxes[2][1:], WANTED)
    assert out.capsules is caps and out.own_radius == 0.117
    assert len(cons.boxes[2]) == 1  # the robot's own constraints are not changed
    # what the asked robot's last step must avoid: a final cell inside the path fails
    far = np.array([[10.0, 10.0, 0.0]])  # exact poses far from the capsule at the origin
    pc, cc = np.array([[20, 2]]), np.array([[22, 2]])
    assert out.violated(2, far, far, pc, cc, (HALF, HALF))[0]
    assert not cons.violated(2, far, far, pc, cc, (HALF, HALF))[0]
    pc, cc = np.array([[20, 14]]), np.array([[20, 20]])  # out of the way: allowed
    assert not out.violated(2, far, far, pc, cc, (HALF, HALF))[0]


def test_make_way_without_other_constraints():
    ask = message("robot_1", (0, 0), wanted=WANTED, push={"robot_5"})
    out = make_way_constraints(None, [ask], N)
    assert [len(b) for b in out.boxes] == [0, 0, len(WANTED)]
    assert out.capsules is None
