"""Enumerating the source–target paths of an acyclic graph."""

from __future__ import annotations

from contactplan.errors import InputError
from contactplan.gcs.graph import ConvexGraph


def _successors(graph: ConvexGraph) -> dict[str, list[str]]:
    out: dict[str, list[str]] = {}
    for u, v in graph.edges:
        out.setdefault(u, []).append(v)
    return out


def count_paths(graph: ConvexGraph, source: str, target: str) -> int:
    """Number of ``source``–``target`` paths (dynamic programming over the edges).

    Raises:
        InputError: a cycle is reachable from ``source`` (paths are then unbounded).
    """
    out = _successors(graph)
    counts: dict[str, int] = {}
    active: set[str] = set()

    def count(u: str) -> int:
        if u == target:
            return 1
        if u in counts:
            return counts[u]
        if u in active:
            raise InputError(f"the graph has a cycle through {u!r}: its paths cannot be enumerated")
        active.add(u)
        counts[u] = sum(count(v) for v in out.get(u, ()))
        active.discard(u)
        return counts[u]

    return count(source)


def all_paths(graph: ConvexGraph, source: str, target: str) -> list[tuple[str, ...]]:
    """Every ``source``–``target`` path of an acyclic graph (depth first, in edge order)."""
    count_paths(graph, source, target)  # rejects cycles
    out = _successors(graph)
    paths: list[tuple[str, ...]] = []
    stack: list[tuple[str, tuple[str, ...]]] = [(source, (source,))]
    while stack:
        u, prefix = stack.pop()
        if u == target:
            paths.append(prefix)
            continue
        stack.extend((v, prefix + (v,)) for v in reversed(out.get(u, [])))
    return paths
