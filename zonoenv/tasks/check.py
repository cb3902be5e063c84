"""The task rules of scenario validation (called by :mod:`zonoenv.scenario.validate`).

Every failure is a :class:`~zonoenv.errors.ScenarioError` naming the field and the
value, as for every other field:

- ``regions[k].name``: a lowercase letter, then lowercase letters, digits and
  underscores, not beginning with ``true``, ``false`` or ``last``; names are unique;
- ``regions[k]``: the region may not lie inside the obstacles (its part outside them
  must have an area);
- ``robots[i].task``: a formula that parses (:mod:`zonoenv.tasks.formula`), names
  only regions of ``[[regions]]``, is satisfiable by some finite trace, and is
  satisfied by some path of the free space at the robot's radius from its start
  (:mod:`zonoenv.tasks.product`). For the last two the message names the
  subformula: the first top-level conjunct that fails on its own, else the whole
  formula.

Translating a formula needs ``ltlf2dfa`` and MONA
(:class:`~zonoenv.errors.DependencyNotInstalled` says what to install); a formula
already in the automaton cache needs neither.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NoReturn

import numpy as np
import shapely

from zonoenv.errors import ScenarioError
from zonoenv.scenario.parts import ScenarioFields as Scenario
from zonoenv.tasks.automaton import TaskAutomaton
from zonoenv.tasks.cache import automaton
from zonoenv.tasks.faces import Faces, TooManyFacesError
from zonoenv.tasks.formula import FormulaError, region_name_problem
from zonoenv.tasks.labels import RegionSet
from zonoenv.tasks.product import ProductGraph

MIN_REGION_AREA = 1e-9  # [m^2] a region's part outside the obstacles must exceed this


def _fail(field_: str, value: object, reason: str) -> NoReturn:
    raise ScenarioError(field_, value, reason)


def validate_regions(s: Scenario) -> RegionSet:
    """Check the names and placement of ``s.regions``; return them as a :class:`RegionSet`."""
    seen: dict[str, int] = {}
    for k, nr in enumerate(s.regions):
        problem = region_name_problem(nr.name)
        if problem:
            _fail(f"regions[{k}].name", nr.name, problem)
        if nr.name in seen:
            _fail(f"regions[{k}].name", nr.name, f"repeats the name of regions[{seen[nr.name]}]")
        seen[nr.name] = k
        free = shapely.difference(nr.region.polygon, s.obstacle_union)
        if not free.area > MIN_REGION_AREA:
            _fail(f"regions[{k}]", nr.region.to_toml_value(), "lies inside the obstacles")
    return RegionSet.build(s.regions)


def validate_tasks(s: Scenario) -> None:
    """Raise ScenarioError for the first region or robot task of ``s`` that breaks a rule."""
    regions = validate_regions(s)
    faces: dict[float, Faces] = {}
    for i, r in enumerate(s.robots):
        if r.task is None:
            continue
        field_ = f"robots[{i}].task"
        a = _automaton(field_, r.task)
        unknown = [name for name in a.atoms if name not in regions.names]
        if unknown:
            known = list(regions.names)
            _fail(field_, r.task, f"names unknown regions {unknown} (regions: {known})")
        if not a.satisfiable:
            sub = _failing_conjunct(a, lambda c: c.satisfiable)
            _fail(field_, r.task, f"is unsatisfiable{sub}")
        if r.radius not in faces:
            try:
                faces[r.radius] = Faces.build(s.free_space(r.radius), regions)
            except TooManyFacesError as err:
                _fail("regions", f"<{len(regions)} regions>", str(err))
        start = np.array([r.start[:2]], dtype=np.float64)

        def realisable(c: TaskAutomaton, radius: float = r.radius, start=start) -> bool:
            return satisfiable_from(c, faces[radius], regions, start)

        if not realisable(a):
            sub = _failing_conjunct(a, realisable)
            _fail(
                field_,
                r.task,
                f"is satisfied by no path of the free space at the robot's radius "
                f"{r.radius:g} m from its start {r.start[:2]}{sub}",
            )


def satisfiable_from(
    a: TaskAutomaton, faces: Faces, regions: RegionSet, start_xy: np.ndarray
) -> bool:
    """Whether some path of the faces from ``start_xy`` ``(1, 2)`` [m] satisfies ``a``."""
    product = ProductGraph(a, faces, regions.weights(a.atoms))
    letter = int(regions.letters(start_xy, a.atoms)[0])
    v0 = product.start(letter, int(faces.locate(start_xy)[0]))
    return product.cheapest(v0.q, v0.face) is not None


def _automaton(field_: str, text: str) -> TaskAutomaton:
    try:
        return automaton(text)
    except FormulaError as err:
        _fail(field_, text, err.reason)


def _failing_conjunct(a: TaskAutomaton, ok: Callable[[TaskAutomaton], bool]) -> str:
    """`` (subformula '...')`` for the first conjunct that fails ``ok`` alone, else the
    note that the conjunction fails as a whole."""
    if len(a.conjuncts) > 1:
        for c in a.conjuncts:
            if not ok(automaton(c)):
                return f" (subformula {c!r})"
        return f" (subformula {a.formula!r}: each conjunct alone passes, together they fail)"
    return f" (subformula {a.formula!r})"


__all__ = ["satisfiable_from", "validate_regions", "validate_tasks"]
