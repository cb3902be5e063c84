"""LTLf formulas of robot tasks: parsing (through ``ltlf2dfa``), atoms, conjuncts.

The syntax is ``ltlf2dfa``'s (De Giacomo and Vardi's LTLf over finite traces):
atoms are region names, ``!`` (not), ``&``, ``|``, ``->``, ``<->``, ``X`` (strong
next), ``WX`` (weak next), ``F``, ``G``, ``U``, ``R``, ``true``, ``false``, ``last``
(the last step), parentheses. Unary operators bind tightest, then ``R``, ``U``, ``&``, ``|``,
``->``, ``<->``: ``F a & G !b`` is ``(F a) & (G !b)``.

The parser reads ``true``, ``false`` and ``last`` as keywords even at the start of
a longer word (``lastmile`` is ``last`` then ``mile``), so region names may not
begin with them (:data:`RESERVED_PREFIXES`); a formula whose words are not the
atoms the parser found is refused, so nothing is ever silently read another way.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

from zonoenv.errors import DependencyNotInstalled

NAME = re.compile(r"[a-z][a-z0-9_]*")
"""A region name: a lowercase letter, then lowercase letters, digits, underscores."""

RESERVED_PREFIXES = ("true", "false", "last")
"""Words the LTLf parser reads as keywords wherever they begin a word."""

MAX_FORMULA_CHARS = 2000
"""Longest task formula accepted (characters)."""

MAX_ATOMS = 12
"""Most distinct regions one task may name (the automaton's table has ``2**atoms`` columns)."""

_WORD = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_OPERATORS = {"X", "WX", "F", "G", "U", "R", "true", "false", "last"}

INSTALL_HINT = "pip install 'zonoenv[tasks]' (ltlf2dfa) and the MONA tool (apt-get install mona)"


class FormulaError(ValueError):
    """A task formula is invalid; ``reason`` says why (the validator adds the field)."""

    def __init__(self, reason: str) -> None:
        self.reason = reason
        super().__init__(reason)


@dataclass(frozen=True)
class ParsedFormula:
    """A parsed task formula.

    Attributes:
        text: the formula as written.
        canonical: the parser's rendering (fully parenthesised).
        atoms: the region names it uses, sorted.
        conjuncts: the top-level conjuncts' renderings (one entry when the formula is
            not a conjunction), to name the part of a formula that fails.
        tree: the ``ltlf2dfa`` formula object.
    """

    text: str
    canonical: str
    atoms: tuple[str, ...]
    conjuncts: tuple[str, ...]
    tree: Any


def region_name_problem(name: object) -> str | None:
    """Why ``name`` cannot be a region name, or None."""
    if not isinstance(name, str) or not NAME.fullmatch(name):
        return "must be a lowercase letter followed by lowercase letters, digits or underscores"
    for word in RESERVED_PREFIXES:
        if name.startswith(word):
            return f"may not begin with {word!r} (a keyword of the LTLf parser)"
    return None


@lru_cache(maxsize=1)
def _parser() -> Any:
    try:
        from ltlf2dfa.parser.ltlf import LTLfParser
    except ImportError as err:  # pragma: no cover - the dev extra installs it
        raise DependencyNotInstalled(f"LTLf tasks need ltlf2dfa: {INSTALL_HINT}") from err
    return LTLfParser()


@lru_cache(maxsize=512)
def parse(text: str) -> ParsedFormula:
    """Parse an LTLf task formula.

    Raises:
        FormulaError: not a string, too long, bad syntax, or words the parser did not
            read as atoms or operators.
        DependencyNotInstalled: ``ltlf2dfa`` is missing.
    """
    if not isinstance(text, str) or not text.strip():
        raise FormulaError("must be a non-empty string (an LTLf formula over region names)")
    if len(text) > MAX_FORMULA_CHARS:
        raise FormulaError(f"is longer than {MAX_FORMULA_CHARS} characters")
    parser = _parser()
    try:
        tree = parser(text)
    except Exception as err:  # lark's errors have no common public base worth naming
        first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise FormulaError(f"is not a valid LTLf formula ({first})") from None
    atoms = tuple(sorted(str(a) for a in tree.find_labels()))
    words = {w for w in _WORD.findall(text) if w not in _OPERATORS}
    stray = sorted(words - set(atoms))
    if stray:
        raise FormulaError(
            f"has words the LTLf parser does not read as region names: {stray} (region "
            f"names are lowercase and may not begin with {list(RESERVED_PREFIXES)})"
        )
    if len(atoms) > MAX_ATOMS:
        raise FormulaError(f"names {len(atoms)} regions, more than the limit of {MAX_ATOMS}")
    parts = getattr(tree, "formulas", None) if type(tree).__name__ == "LTLfAnd" else None
    conjuncts = tuple(str(f) for f in parts) if parts else (str(tree),)
    return ParsedFormula(text, str(tree), atoms, conjuncts, tree)


__all__ = [
    "INSTALL_HINT",
    "MAX_ATOMS",
    "MAX_FORMULA_CHARS",
    "NAME",
    "RESERVED_PREFIXES",
    "FormulaError",
    "ParsedFormula",
    "parse",
    "region_name_problem",
]
