"""The automata that ltlf2dfa and MONA give, checked against an evaluator of our own.

``ltlf_oracle`` parses and evaluates LTLf by the textbook semantics and shares no
code with :mod:`zonoenv.tasks`; every claim of the automaton (acceptance of a trace,
a state from which nothing can succeed, the least number of letters to success)
is checked against it on random formulas and traces.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.zonoenv.tasks import ltlf_oracle as oracle
from zonoenv.tasks.cache import automaton
from zonoenv.tasks.mona import read_mona

ATOMS = ("a", "b", "c")


def _formulas(depth: int) -> st.SearchStrategy[oracle.Node]:
    leaf = st.one_of(
        st.sampled_from([oracle.Node("atom", name=a) for a in ATOMS]),
        st.sampled_from([oracle.Node("true"), oracle.Node("false"), oracle.Node("last")]),
    )
    if depth == 0:
        return leaf
    sub = _formulas(depth - 1)
    unary = st.builds(
        lambda op, x: oracle.Node(op, (x,)), st.sampled_from(["!", "X", "WX", "F", "G"]), sub
    )
    binary = st.builds(
        lambda op, x, y: oracle.Node(op, (x, y)),
        st.sampled_from(["&", "|", "->", "U", "R"]),
        sub,
        sub,
    )
    return st.one_of(leaf, unary, binary)


TRACES = st.lists(st.sets(st.sampled_from(ATOMS)), min_size=1, max_size=7)


def _letters(a, trace):
    return [a.letter(s) for s in trace]


@settings(max_examples=60)
@given(node=_formulas(3), trace=TRACES)
def test_acceptance_matches_the_oracle(node, trace):
    text = oracle.render(node)
    a = automaton(text)
    assert a.accepts(_letters(a, trace)) == oracle.holds(text, trace), text


@settings(max_examples=40)
@given(node=_formulas(3), trace=TRACES)
def test_dead_states_and_distances_match_the_oracle(node, trace):
    """After each prefix: a state that is not live admits no satisfying extension (checked
    on every extension up to 2 letters), and a live state at distance d has one of
    exactly d more letters and none shorter (checked exhaustively for d <= 2)."""
    text = oracle.render(node)
    a = automaton(text)
    letters = sorted({frozenset(s) for r in range(4) for s in itertools.combinations(ATOMS, r)})
    states = a.run(_letters(a, trace))
    for k, q in enumerate(states.tolist()):
        prefix = trace[: k + 1]
        d = int(a.distance[q])
        if d < 0:
            for n in range(3):
                for ext in itertools.product(letters, repeat=n):
                    assert not oracle.holds(text, prefix + [set(e) for e in ext]), text
        elif d <= 2:
            for n in range(d + 1):
                ok = any(
                    oracle.holds(text, prefix + [set(e) for e in ext])
                    for ext in itertools.product(letters, repeat=n)
                )
                assert ok == (n == d), (text, prefix, n, d)


@settings(max_examples=30)
@given(node=_formulas(2))
def test_satisfiable_matches_a_search_of_short_traces(node):
    """``satisfiable`` is True iff some trace satisfies the formula; for formulas of depth 2
    a trace of at most 4 steps suffices to find one (the oracle searches them all)."""
    text = oracle.render(node)
    letters = [set(s) for r in range(4) for s in itertools.combinations(ATOMS, r)]
    found = any(
        oracle.holds(text, list(t))
        for n in range(1, 5)
        for t in itertools.product(letters, repeat=n)
    )
    assert automaton(text).satisfiable == found, text


@pytest.mark.parametrize(
    ("formula", "trace", "first"),
    [
        ("F(pickup & F dropoff) & G !hazard", [set(), {"pickup"}, set(), {"dropoff"}], 3),
        ("F(pickup & F dropoff) & G !hazard", [{"dropoff"}, {"pickup"}, {"hazard"}], None),
        ("F(a & F(b & F c))", [{"a"}, {"c"}, {"b"}, {"c"}], 3),
        ("(!b U a) & F b", [{"a"}, {"b"}], 1),
        ("(!b U a) & F b", [{"b"}, {"a"}, {"b"}], None),
    ],
)
def test_shipped_style_tasks(formula, trace, first):
    """The first prefix the automaton accepts is the oracle's."""
    a = automaton(formula)
    states = a.run(_letters(a, trace))
    accepted = np.flatnonzero(a.accepting[states])
    got = int(accepted[0]) if len(accepted) else None
    assert got == oracle.first_satisfied(formula, trace)
    assert got == first


def test_unsatisfiable_formula_is_one_dead_state():
    a = automaton("F a & G !a")
    assert a.n_states == 1 and not a.satisfiable and not a.live.any()


def test_reading_mona_refuses_foreign_text():
    from zonoenv.tasks.mona import TaskTranslationError

    with pytest.raises(TaskTranslationError, match="cannot read MONA"):
        read_mona("hello", ("a",), "F a")
    good = (
        "DFA for formula with free variables: A \nInitial state: 0\nAccepting states: 2 \n"
        "State 0: X -> state 1\nState 1: 0 -> state 1\n"
    )  # state 1 has no transition on a
    with pytest.raises(TaskTranslationError, match="not complete"):
        read_mona(good, ("a",), "F a")
