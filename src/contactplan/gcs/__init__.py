"""Shortest paths in a graph of convex sets, on top of pydrake ``GraphOfConvexSets``.

Vertices are convex programs (for contact modes: SDP relaxations of their QCQPs) with
named *ports* -- affine expressions of the vertex variables, such as the first and the
last state of a trajectory segment. Edges equate the port of one vertex with the port of
the next. :mod:`~contactplan.gcs.graph` wires the graph by name,
:mod:`~contactplan.gcs.shortest_path` solves the convex relaxation (a certified lower
bound), samples paths from its flows and solves the convex restriction on each (or on every
path, for the tightest bound the vertex sets give).
"""

from contactplan.gcs.graph import ConvexGraph, VertexProgram
from contactplan.gcs.shortest_path import (
    BoundKind,
    PathBound,
    PathCandidate,
    RelaxedSolution,
    all_paths,
    count_paths,
    path_bound,
    restrict,
    restrict_all,
    sample_paths,
    solve_relaxation,
    solve_relaxations,
)

__all__ = [
    "BoundKind",
    "ConvexGraph",
    "PathBound",
    "PathCandidate",
    "RelaxedSolution",
    "VertexProgram",
    "all_paths",
    "count_paths",
    "path_bound",
    "restrict",
    "restrict_all",
    "sample_paths",
    "solve_relaxation",
    "solve_relaxations",
]
