"""An LTLf evaluator of its own, for the tests: shares nothing with :mod:`zonoenv.tasks`.

Its own recursive-descent parser of the task syntax (the precedence of
``ltlf2dfa``: unary operators, then ``R``, ``U``, ``&``, ``|``, ``->``; ``U`` and
``R`` group to the right, ``->`` to the left) and the textbook finite-trace
semantics (De Giacomo and Vardi 2013), evaluated backward over the positions of a
trace with one truth array per subformula. A trace is a list of sets of atom
names, one per step, never empty.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

_TOKEN = re.compile(r"\s*(->|WX|[()!&|XFGUR]|[a-z][a-z0-9_]*)")


@dataclass(frozen=True)
class Node:
    op: str  # "atom", "true", "false", "last", "!", "X", "WX", "F", "G", "&", "|", "->", "U", "R"
    args: tuple = ()
    name: str = ""


def tokenize(text: str) -> list[str]:
    out, pos = [], 0
    text = text.rstrip()
    while pos < len(text):
        m = _TOKEN.match(text, pos)
        if m is None:
            raise ValueError(f"bad character at {pos} in {text!r}")
        out.append(m.group(1))
        pos = m.end()
    return out


class _Parser:
    def __init__(self, tokens: list[str]) -> None:
        self.t, self.k = tokens, 0

    def peek(self) -> str | None:
        return self.t[self.k] if self.k < len(self.t) else None

    def take(self, tok: str | None = None) -> str:
        got = self.peek()
        if got is None or (tok is not None and got != tok):
            raise ValueError(f"expected {tok!r}, got {got!r}")
        self.k += 1
        return got

    def formula(self) -> Node:
        node = self.disjunction()
        while self.peek() == "->":  # left to right, as ltlf2dfa
            self.take()
            node = Node("->", (node, self.disjunction()))
        return node

    def disjunction(self) -> Node:
        node = self.conjunction()
        while self.peek() == "|":
            self.take()
            node = Node("|", (node, self.conjunction()))
        return node

    def conjunction(self) -> Node:
        node = self.until()
        while self.peek() == "&":
            self.take()
            node = Node("&", (node, self.until()))
        return node

    def until(self) -> Node:
        left = self.release()
        if self.peek() == "U":  # right to left
            self.take()
            return Node("U", (left, self.until()))
        return left

    def release(self) -> Node:
        left = self.unary()
        if self.peek() == "R":
            self.take()
            return Node("R", (left, self.release()))
        return left

    def unary(self) -> Node:
        tok = self.peek()
        if tok in ("!", "X", "WX", "F", "G"):
            self.take()
            return Node(tok, (self.unary(),))
        if tok == "(":
            self.take()
            node = self.formula()
            self.take(")")
            return node
        tok = self.take()
        if tok in ("true", "false", "last"):
            return Node(tok)
        if re.fullmatch(r"[a-z][a-z0-9_]*", tok):
            return Node("atom", name=tok)
        raise ValueError(f"unexpected {tok!r}")


def parse(text: str) -> Node:
    p = _Parser(tokenize(text))
    node = p.formula()
    if p.peek() is not None:
        raise ValueError(f"trailing {p.peek()!r} in {text!r}")
    return node


def truth(node: Node, trace: list[set[str]]) -> list[bool]:
    """Per position ``i`` of ``trace``, whether ``trace, i`` satisfies ``node``."""
    n = len(trace)
    op = node.op
    if op == "atom":
        return [node.name in s for s in trace]
    if op == "true":
        return [True] * n
    if op == "false":
        return [False] * n
    if op == "last":
        return [i == n - 1 for i in range(n)]
    sub = [truth(a, trace) for a in node.args]
    if op == "!":
        return [not v for v in sub[0]]
    if op == "&":
        return [x and y for x, y in zip(sub[0], sub[1], strict=True)]
    if op == "|":
        return [x or y for x, y in zip(sub[0], sub[1], strict=True)]
    if op == "->":
        return [(not x) or y for x, y in zip(sub[0], sub[1], strict=True)]
    if op == "X":
        return [i + 1 < n and sub[0][i + 1] for i in range(n)]
    if op == "WX":
        return [i + 1 >= n or sub[0][i + 1] for i in range(n)]
    out = [False] * n
    if op == "F":
        acc = False
        for i in range(n - 1, -1, -1):
            acc = acc or sub[0][i]
            out[i] = acc
        return out
    if op == "G":
        acc = True
        for i in range(n - 1, -1, -1):
            acc = acc and sub[0][i]
            out[i] = acc
        return out
    if op == "U":  # psi now, or phi now and (phi U psi) next
        acc = False
        for i in range(n - 1, -1, -1):
            acc = sub[1][i] or (sub[0][i] and acc)
            out[i] = acc
        return out
    if op == "R":  # psi now and (phi now, or (phi R psi) next; true past the end)
        acc = True
        for i in range(n - 1, -1, -1):
            acc = sub[1][i] and (sub[0][i] or acc)
            out[i] = acc
        return out
    raise ValueError(op)


def holds(formula: str, trace: list[set[str]]) -> bool:
    """Whether the non-empty ``trace`` satisfies ``formula`` (at its first position)."""
    if not trace:
        raise ValueError("an LTLf trace has at least one step")
    return truth(parse(formula), trace)[0]


def first_satisfied(formula: str, trace: list[set[str]]) -> int | None:
    """The least ``k`` such that the prefix ``trace[: k + 1]`` satisfies ``formula``."""
    node = parse(formula)
    for k in range(len(trace)):
        if truth(node, trace[: k + 1])[0]:
            return k
    return None


def render(node: Node) -> str:
    """Fully parenthesised text of ``node`` (for generated formulas)."""
    if node.op == "atom":
        return node.name
    if not node.args:
        return node.op
    if len(node.args) == 1:
        return f"{node.op}({render(node.args[0])})"
    return f"({render(node.args[0])} {node.op} {render(node.args[1])})"


__all__ = ["Node", "first_satisfied", "holds", "parse", "render", "truth"]
