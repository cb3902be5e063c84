"""Which episode a worker runs next: larger fleets first, and each worker keeps to its group.

What an episode costs beyond its rollout is the policy's reset: the
abstraction controllers build their offline stage (covering, graph,
controllers loaded from the disk cache, or synthesised on a cache miss).
A worker reuses that stage for the next episode of the same scenario, so
the episodes are dealt out in *affinity groups*, and a worker that finishes
an episode takes the next one of its own group:

* a scenario with a fixed layout: the group is ``(scenario, policy)``; its
  offline stage is built once per worker that works on it;
* a scenario whose layout follows the episode seed (``random``): the group is
  ``(scenario, index)``, one layout with every policy; the first policy that
  needs the layout's controllers synthesises them and the others load them
  from the disk cache, and no two workers synthesise the same layout at once.

A free worker whose group is done takes the first group that no other
worker holds; when every remaining group is held, it helps the one with the
most episodes left (from its end), which balances the end of the sweep.
Groups are ordered with the larger fleets first, whose episodes are the
longest (the longest-processing-time-first rule), so the short ones fill the
workers evenly at the end.
"""

from __future__ import annotations

from collections import OrderedDict, deque
from collections.abc import Hashable, Iterable, Sequence

from controllers.evaluation.episodes import EpisodeSpec, layout_seed, resolve_scenario


def affinity(spec: EpisodeSpec) -> tuple:
    """The affinity group of ``spec`` (see the module docstring)."""
    if layout_seed(spec.scenario, spec.seed) is not None:
        return (spec.scenario, "#", spec.index)
    return (spec.scenario, spec.policy)


def execution_order(specs: Sequence[EpisodeSpec], by_layout: bool = True) -> list[EpisodeSpec]:
    """``specs`` in running order: larger fleets first, then grouped by :func:`affinity`.

    Within a scenario the listed order is kept, except that with ``by_layout``
    a seeded scenario runs layout by layout (every policy on layout 0, then
    layout 1, ...). Without it (for a backend that cannot keep a layout on one
    worker, Ray), a seeded scenario keeps the listed order too, policy by
    policy, so that concurrent episodes are on different layouts and the
    later policies find every layout's controllers in the disk cache.
    """
    sizes: dict[str, int] = {}
    for spec in specs:
        if spec.scenario not in sizes:
            sizes[spec.scenario] = resolve_scenario(spec.scenario, spec.seed).n_robots
    group = affinity if by_layout else (lambda s: (s.scenario, s.policy))
    first: dict[Hashable, int] = {}
    for k, spec in enumerate(specs):
        first.setdefault(spec.scenario, k)
        first.setdefault(group(spec), k)
    return sorted(
        specs,
        key=lambda s: (-sizes[s.scenario], first[s.scenario], first[group(s)]),
    )


class AffinityQueue:
    """Episodes waiting to run, by affinity group (in :func:`execution_order`)."""

    def __init__(self, specs: Iterable[EpisodeSpec]):
        self._groups: OrderedDict[tuple, deque[EpisodeSpec]] = OrderedDict()
        for spec in execution_order(list(specs)):
            self._groups.setdefault(affinity(spec), deque()).append(spec)

    def __len__(self) -> int:
        return sum(len(q) for q in self._groups.values())

    def push_front(self, spec: EpisodeSpec) -> None:
        """Put ``spec`` back to run next in its group (a retry)."""
        group = affinity(spec)
        if group not in self._groups:
            self._groups[group] = deque()
            self._groups.move_to_end(group, last=False)
        self._groups[group].appendleft(spec)

    def take(self, group: tuple | None, held: set[tuple]) -> tuple[EpisodeSpec, tuple] | None:
        """The next episode for a worker of ``group``, and the worker's group from now on.

        Args:
            group: the worker's current group (None for a new worker).
            held: the groups other busy workers hold.

        Returns:
            ``(spec, group)``, or None when nothing is left.
        """
        if group is not None and self._groups.get(group):
            return self._pop(group, front=True), group
        for key, queue in self._groups.items():
            if queue and key not in held:
                return self._pop(key, front=True), key
        left = [(len(q), key) for key, q in self._groups.items() if q]
        if not left:
            return None
        _, key = max(left, key=lambda item: item[0])
        return self._pop(key, front=False), key

    def _pop(self, key: tuple, front: bool) -> EpisodeSpec:
        queue = self._groups[key]
        spec = queue.popleft() if front else queue.pop()
        if not queue:
            del self._groups[key]
        return spec


__all__ = ["AffinityQueue", "affinity", "execution_order"]
