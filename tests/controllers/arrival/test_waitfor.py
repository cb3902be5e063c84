"""The wait-for graph (controllers/arrival/waitfor.py): deadlocks are exactly the cycles
among robots standing still, checked against networkx's cycle finder on random graphs."""

from __future__ import annotations

import networkx as nx
from hypothesis import given, settings
from hypothesis import strategies as st

from controllers.arrival.directives import WaitReason
from controllers.arrival.waitfor import Wait, deadlocks

B = WaitReason.BLOCKED


def test_a_cycle_of_robots_standing_still_is_a_deadlock_and_a_chain_is_not():
    chain = [Wait("a", "b", B), Wait("b", "c", B)]
    assert deadlocks(chain, {"a", "b", "c"}) == []
    cycle = [*chain, Wait("c", "a", WaitReason.PASSAGE)]
    assert deadlocks(cycle, {"a", "b", "c"}) == [("a", "b", "c")]
    assert deadlocks(cycle, {"a", "b"}) == []  # c moves: it is not stuck
    assert deadlocks([Wait("a", "a", B)], {"a"}) == [("a",)]


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.tuples(st.integers(0, 7), st.integers(0, 7)), max_size=20),
    st.sets(st.integers(0, 7)),
)
def test_deadlocks_are_the_cyclic_components_of_the_still_robots(edges, still):
    waits = [Wait(f"r{a}", f"r{b}", B) for a, b in edges]
    names = {f"r{k}" for k in still}
    got = {frozenset(c) for c in deadlocks(waits, names)}
    g = nx.DiGraph()
    g.add_edges_from((w.robot, w.on) for w in waits if w.robot in names and w.on in names)
    want = {
        frozenset(c)
        for c in nx.strongly_connected_components(g)
        if len(c) > 1 or any(g.has_edge(v, v) for v in c)
    }
    assert got == want
