"""Alg. 2 (intersection graph), G-bar, Lemma 1 and the shortest route of each robot.

One job per module, in reading order:

* :mod:`.free_space`: the free space of the robot's centre (obstacles and
  boundary grown by the clearance), each cell's free part and its components;
* :mod:`.alg2`: Alg. 2, the cells joined by admissible intersections;
* :mod:`.crossings`: the crossing digraph the routes are searched in, with its
  start and goal terminals (G-bar's edges, at the level of components);
* :mod:`.layer`: all of the above for one clearance, built in one call;
* :mod:`.lemma1`: Lemma 1, as a check of a route and as a choice of regions
  along given cells;
* :mod:`.path`: the shortest route (Dijkstra), its straightened waypoints and path;
* :mod:`.diagnosis`: the error that says why a robot has no route;
* :mod:`.route` (:class:`Route`) and :mod:`.route_graph` (:class:`RouteGraph`, the
  entry point).

What the paper leaves open, and our choices, are told in each module's docstring:
free parts and swallowed cells (:mod:`.free_space`), admissibility (:mod:`.alg2`),
G-bar and the route's cost (:mod:`.crossings`), Lemma 1 as checked (:mod:`.lemma1`),
waypoints and path (:mod:`.path`), re-routing (:mod:`.route_graph`).
"""

from __future__ import annotations

from controllers.abstraction.graph.free_space import MIN_AREA
from controllers.abstraction.graph.route import Route
from controllers.abstraction.graph.route_graph import RouteGraph

__all__ = ["MIN_AREA", "Route", "RouteGraph"]
