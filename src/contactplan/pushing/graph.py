"""Wiring of the contact-mode graph of seed talk 000.

Vertices: one face-contact mode f_i per usable face; for each unordered pair of faces
{i, j} a copy n^{ij}_k of every collision-free region R_k (so a path can travel from
f_i to f_j without reusing a vertex), one copy for the approach from the source and one
for the retreat to the target. Edges (continuity of the port (p, c, s, q)):

* n_k ↔ n_l within one copy whenever R_k ∩ R_l ≠ ∅;
* f_i ↔ n^{ij}_{r(i)} and f_j ↔ n^{ij}_{r(j)}, where r(i) is the region in front of face i;
* source → n^{start}_k if the pusher start lies in R_k, n^{start}_{r(i)} → f_i;
* f_i → n^{end}_{r(i)}, n^{end}_k → target if the pusher goal lies in R_k;
* n^{start}_k → target (pure pusher motion when start and goal poses coincide).

Face-contact vertices carry the SDP relaxation of their QCQP; non-collision vertices
are convex programs and enter as they are.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from itertools import combinations

import numpy as np

from contactplan.errors import InputError
from contactplan.gcs.graph import ConvexGraph, VertexProgram
from contactplan.pushing.modes import FaceContactMode, NonCollisionMode
from contactplan.pushing.problem import PushingProblem
from contactplan.pushing.regions import Region, collision_free_regions, contact_range, region_adjacency
from contactplan.relax.relaxation import relax

log = logging.getLogger(__name__)

SOURCE, TARGET = "source", "target"


@dataclass
class ModeGraph:
    """The graph and the mode objects behind its vertices.

    Attributes:
        graph: the convex graph (GCS) with relaxed face modes.
        modes: {vertex name: mode}.
        relaxations: {face vertex name: Relaxation} (moment blocks for tightness).
        regions: collision-free regions (non-dimensional).
        build_time_s: time spent building and relaxing.
    """

    graph: ConvexGraph
    modes: dict[str, object] = field(default_factory=dict)
    relaxations: dict[str, object] = field(default_factory=dict)
    regions: list[Region] = field(default_factory=list)
    build_time_s: float = 0.0

    @property
    def size(self) -> dict[str, int]:
        size = dict(self.graph.size)
        size["psd_blocks"] = sum(r.num_psd_blocks for r in self.relaxations.values())
        size["relaxed_variables"] = sum(r.num_variables for r in self.relaxations.values())
        return size


def _scaled_region(region: Region, rho: float) -> Region:
    return Region(region.A, region.b / rho, region.faces, region.distance_normal, region.distance_offset / rho)


def face_modes(problem: PushingProblem) -> list[FaceContactMode]:
    """One sticking face-contact mode per face the pusher can touch."""
    cfg, slider, rho = problem.config, problem.slider, problem.rho
    R = cfg.physics.pusher_radius_m
    modes = []
    for i in range(slider.num_faces):
        span = contact_range(slider, i, R)
        if span is None:
            continue
        v0, v1 = slider.face(i)
        modes.append(
            FaceContactMode(
                name=f"face_{i}",
                face=i,
                v0=v0 / rho,
                v1=v1 / rho,
                normal=slider.face_normal(i),
                contact_range=span,
                radius=R / rho,
                mu=cfg.physics.friction_pusher,
                vertices=slider.outline / rho,
                num_knots=cfg.knots_face,
                half_workspace=0.5 * cfg.workspace_m / rho,
                max_force=cfg.max_step_translation_m / rho,
                max_rotation=cfg.max_step_rotation_rad,
                costs=cfg.costs,
            )
        )
    if not modes:
        raise InputError(f"no face of slider {slider.name!r} can be touched by a pusher of radius {R} m.")
    return modes


def build_mode_graph(problem: PushingProblem) -> ModeGraph:
    """Build and relax every mode, then wire the graph (see module docstring)."""
    from pydrake.solvers import MathematicalProgram

    start_time = time.perf_counter()
    cfg, rho = problem.config, problem.rho
    half_ws = 0.5 * cfg.workspace_m / rho
    regions = [
        _scaled_region(r, rho)
        for r in collision_free_regions(problem.slider, cfg.physics.pusher_radius_m, problem.region_half_side_m)
    ]
    region_of_face = {f: k for k, r in enumerate(regions) for f in r.faces}
    adjacency = region_adjacency(regions)
    mg = ModeGraph(graph=ConvexGraph(), regions=regions)
    g = mg.graph

    src, tgt = problem.port_value(problem.start, problem.pusher_start), problem.port_value(problem.goal, problem.pusher_goal)
    g.add_point(SOURCE, src)
    g.add_point(TARGET, tgt)

    faces = [m for m in face_modes(problem) if m.face in region_of_face]
    for mode in faces:
        prog = MathematicalProgram()
        variables = mode.add_to(prog)
        relaxation = relax(prog, mode.groups(variables), cfg.relaxation)
        g.add_vertex(mode.name, VertexProgram(relaxation.program, mode.ports(variables), variables))
        mg.modes[mode.name] = mode
        mg.relaxations[mode.name] = relaxation

    def add_region_copy(tag: str) -> list[str]:
        names = []
        for k, region in enumerate(regions):
            mode = NonCollisionMode(f"free_{tag}_r{k}", region, cfg.knots_free, half_ws, cfg.costs)
            prog = MathematicalProgram()
            variables = mode.add_to(prog)
            g.add_vertex(mode.name, VertexProgram(prog, mode.ports(variables), variables))
            mg.modes[mode.name] = mode
            names.append(mode.name)
        for k, l in adjacency:
            g.add_edge(names[k], names[l])
            g.add_edge(names[l], names[k])
        return names

    start_copy = add_region_copy("start")
    q_start, q_goal = src[4:], tgt[4:]
    for k, region in enumerate(regions):
        if region.contains(q_start):
            g.add_edge(SOURCE, start_copy[k], port_u="state")
    for mode in faces:
        g.add_edge(start_copy[region_of_face[mode.face]], mode.name)

    end_copy = add_region_copy("end")
    for k, region in enumerate(regions):
        if region.contains(q_goal):
            g.add_edge(end_copy[k], TARGET, port_v="state")
            g.add_edge(start_copy[k], TARGET, port_v="state")
    for mode in faces:
        g.add_edge(mode.name, end_copy[region_of_face[mode.face]])

    for fi, fj in combinations(faces, 2):
        copy = add_region_copy(f"{fi.face}_{fj.face}")
        for f in (fi, fj):
            g.add_edge(f.name, copy[region_of_face[f.face]])
            g.add_edge(copy[region_of_face[f.face]], f.name)

    if not any(u == SOURCE for u, _ in g.edges):
        raise InputError(
            f"pusher start {problem.pusher_start.tolist()} lies in no collision-free region of the slider at its start pose."
        )
    if not any(v == TARGET for _, v in g.edges):
        raise InputError(
            f"pusher goal {problem.pusher_goal.tolist()} lies in no collision-free region of the slider at its goal pose."
        )
    mg.build_time_s = time.perf_counter() - start_time
    log.info("graph built: %s in %.2f s", mg.size, mg.build_time_s)
    return mg
