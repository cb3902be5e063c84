"""The paper's offline half: grid, posts, synthesis, controller; covering, graph, planner.

Reading order, as in SCOTS: :mod:`grid` (UniformGrid) -> :mod:`posts`
(the unicycle's offset boxes and growth bound) -> :mod:`synthesis`
(reach-avoid value function) -> :mod:`controller` (StaticController with
``get_control`` / ``peek_control``) -> :mod:`store` (files and cache).

Per robot, the paper's Section III: :mod:`covering` (Alg. 1) -> :mod:`graph`
(Alg. 2, G-bar, Lemma 1, the route; one step per file) -> :mod:`local_problem`
(eqs. (7)-(8) for one route cell) -> :mod:`planner` (the chained local
controllers, :mod:`plan`) -> :class:`controllers.policies.OfflineController`.
"""

from __future__ import annotations

from controllers._lazy import lazy_exports

_EXPORTS = {
    "ControllerCache": "controllers.abstraction.store",
    "Covering": "controllers.abstraction.covering",
    "Problem": "controllers.abstraction.problem",
    "ReachAvoidResult": "controllers.abstraction.synthesis",
    "RealisabilityError": "controllers.errors",
    "Route": "controllers.abstraction.graph",
    "RouteGraph": "controllers.abstraction.graph",
    "StaticController": "controllers.abstraction.controller",
    "UniformGrid": "controllers.abstraction.grid",
    "UnicyclePosts": "controllers.abstraction.posts",
    "cover": "controllers.abstraction.covering",
    "cover_scenario": "controllers.abstraction.covering",
    "input_grid": "controllers.abstraction.grid",
    "load": "controllers.abstraction.store",
    "load_problem": "controllers.abstraction.problem",
    "problem_from_dict": "controllers.abstraction.problem",
    "save": "controllers.abstraction.store",
    "solve_reach_avoid": "controllers.abstraction.synthesis",
    "state_grid": "controllers.abstraction.grid",
    "synthesize": "controllers.abstraction.problem",
    "unicycle_posts": "controllers.abstraction.posts",
}

__all__ = sorted(_EXPORTS)


__getattr__, __dir__ = lazy_exports("controllers.abstraction", _EXPORTS, globals())
