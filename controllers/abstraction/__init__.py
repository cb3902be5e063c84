"""The paper's offline half: grid, posts, synthesis, controller; covering, graph, planner.

Reading order, as in SCOTS: :mod:`grid` (UniformGrid) -> :mod:`posts`
(the unicycle's offset boxes and growth bound) -> :mod:`synthesis`
(reach-avoid value function) -> :mod:`controller` (StaticController with
``get_control`` / ``peek_control``) -> :mod:`store` (files and cache).
"""

from __future__ import annotations

from controllers.abstraction.controller import StaticController
from controllers.abstraction.covering import Covering, cover, cover_scenario
from controllers.abstraction.graph import Route, RouteGraph
from controllers.abstraction.grid import UniformGrid, input_grid, state_grid
from controllers.abstraction.posts import UnicyclePosts, unicycle_posts
from controllers.abstraction.problem import Problem, load_problem, problem_from_dict, synthesize
from controllers.abstraction.store import ControllerCache, load, save
from controllers.abstraction.synthesis import ReachAvoidResult, solve_reach_avoid
from controllers.errors import RealisabilityError

__all__ = [
    "ControllerCache",
    "Covering",
    "Problem",
    "ReachAvoidResult",
    "RealisabilityError",
    "Route",
    "RouteGraph",
    "StaticController",
    "UnicyclePosts",
    "UniformGrid",
    "cover",
    "cover_scenario",
    "input_grid",
    "load",
    "load_problem",
    "problem_from_dict",
    "save",
    "solve_reach_avoid",
    "state_grid",
    "synthesize",
    "unicycle_posts",
]
