"""Paths drawn from the relaxed flows.

A walk from the source takes each outgoing edge e of its current vertex (to a vertex not
yet visited, with φ_e above ``flow_tolerance``) with probability φ_e / Σ φ over those
edges, and steps back where it is stuck. Each walk ends at the target (the flows of a
solved relaxation carry one unit from source to target). Distinct paths are returned
most likely first: by the product of their edges' flows, ties in the order drawn. A
``numpy`` generator seeded with ``seed`` makes the draws reproducible.
"""

from __future__ import annotations

import numpy as np


def _successors(flows: dict[tuple[str, str], float], tolerance: float) -> dict[str, list[tuple[str, float]]]:
    out: dict[str, list[tuple[str, float]]] = {}
    for (u, v), phi in flows.items():
        if phi > tolerance:
            out.setdefault(u, []).append((v, phi))
    return out


def _walk(out, source: str, target: str, rng: np.random.Generator) -> tuple[str, ...] | None:
    """One walk (None where every branch from the source is stuck)."""
    path, visited = [source], {source}
    tried: dict[int, set[str]] = {}
    while path[-1] != target:
        depth = len(path) - 1
        options = [(v, phi) for v, phi in out.get(path[-1], ()) if v not in visited and v not in tried.get(depth, set())]
        if not options:
            if depth == 0:
                return None
            tried.pop(depth, None)
            tried.setdefault(depth - 1, set()).add(path.pop())
            continue
        weights = np.array([phi for _, phi in options])
        pick = options[int(rng.choice(len(options), p=weights / weights.sum()))][0]
        path.append(pick)
        visited.add(pick)
    return tuple(path)


def sample_flow_paths(
    flows: dict[tuple[str, str], float],
    source: str,
    target: str,
    max_paths: int,
    seed: int = 0,
    max_trials: int | None = None,
    flow_tolerance: float = 1e-5,
) -> list[tuple[str, ...]]:
    """Up to ``max_paths`` distinct source–target paths from ``flows`` (module docstring),
    after at most ``max_trials`` walks (default max(100, 20 max_paths))."""
    if max_paths <= 0:
        return []
    out = _successors(flows, flow_tolerance)
    rng = np.random.default_rng(seed)
    found: list[tuple[str, ...]] = []
    for _ in range(max_trials if max_trials is not None else max(100, 20 * max_paths)):
        path = _walk(out, source, target, rng)
        if path is None:
            break
        if path not in found:
            found.append(path)
            if len(found) >= max_paths:
                break
    weight = {p: float(np.prod([flows[(a, b)] for a, b in zip(p, p[1:])])) for p in found}
    return sorted(found, key=lambda p: -weight[p])
