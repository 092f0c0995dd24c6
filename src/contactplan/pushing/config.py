"""Configuration of the planar pushing planner: physics, discretization, costs, solvers."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

from contactplan.errors import InputError
from contactplan.relax.relaxation import RelaxationOptions
from contactplan.relax.solvers import SolverChoice


def _positive(owner: str, **values: float) -> None:
    for name, value in values.items():
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise InputError(f"{owner}.{name} must be a positive finite number; got {value!r}.")


@dataclass(frozen=True)
class PhysicsConfig:
    """Physical parameters (defaults of the RSS 2024 experiments).

    Attributes:
        mass_kg: slider mass (kg).
        friction_table: Coulomb friction coefficient slider/table.
        friction_pusher: Coulomb friction coefficient pusher/slider.
        gravity_mps2: gravitational acceleration (m/s²).
        pusher_radius_m: radius R of the disk pusher (m).
    """

    mass_kg: float = 0.1
    friction_table: float = 0.5
    friction_pusher: float = 0.1
    gravity_mps2: float = 9.81
    pusher_radius_m: float = 0.015

    def __post_init__(self) -> None:
        _positive("PhysicsConfig", **asdict(self))


@dataclass(frozen=True)
class CostConfig:
    """Weights of the mode costs (dimensionless: lengths in units of ρ = τ_max/f_max).

    Face contact: Σ_k w_vertex · mean_i ‖Δp_{v_i,k}‖² + w_force · ‖λ_k‖² + contact_cost.
    Non-collision: Σ_k w_pusher · ‖Δp_SP,k‖² + w_distance · Σ_interior 1/φ(p_SP,k).

    Attributes:
        w_vertex: weight of the mean squared slider-vertex displacement.
        w_force: weight of the squared (non-dimensional) contact force.
        contact_cost: constant cost C of each face-contact mode on the path.
        w_pusher: weight of the squared pusher displacement in non-collision modes.
        w_distance: weight of the inverse distance to the slider face in non-collision modes.
    """

    w_vertex: float = 1.0
    w_force: float = 1.0
    contact_cost: float = 1.0
    w_pusher: float = 1.0
    w_distance: float = 0.1

    def __post_init__(self) -> None:
        for name, value in asdict(self).items():
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise InputError(f"CostConfig.{name} must be a non-negative finite number; got {value!r}.")


LOCALIZABLE = ("contact_point", "normal_force")
"""Names of the face-mode variables ``PushingConfig.localize`` accepts."""


@dataclass(frozen=True)
class PushingConfig:
    """Everything the pushing planner needs besides the slider and the poses.

    Attributes:
        physics: physical parameters.
        costs: cost weights.
        knots_face: knot points per face-contact mode (≥ 2).
        free_steps: straight pusher steps per collision-free region in non-collision
            modes (≥ 1).
        graph_layout: ``"tree"`` (default): one face vertex per contact history (the
            faces touched before), reached and left through tries of region vertices,
            so flows never merge and the relaxation cannot swap slider poses between
            histories; ``"layered"``: the k-th contact of a path uses the k-th copy of
            the face vertices, leaving a face through a copy of the regions per face
            (acyclic, much smaller, looser); ``"exits"``: like layered without layers
            (cyclic); ``"regions"``: the talk's layout, one non-collision vertex per
            region and per pair of faces. See :mod:`contactplan.pushing.graph`.
        max_contacts: face contacts a path may make (``"tree"`` and ``"layered"``); the
            lower bound certifies plans with at most this many contacts. ``None``
            (default): 3 for ``"layered"``; for ``"tree"`` the largest K ≤ 3 whose tree
            has at most ``max_histories`` face histories (box: 3, T: 2).
        max_histories: size limit of the automatic ``max_contacts`` of ``"tree"``.
        route_slack: regions a pusher route of ``"tree"`` may have beyond the fewest
            needed to go around the slider.
        workspace_m: side length of the square workspace centred at the origin (m).
        max_step_rotation_rad: largest slider rotation between two knots (rad, < π/2).
        max_step_translation_m: largest slider translation between two knots (m).
        integration: how a face-contact step maps the force to the displacement:
            ``"euler"`` (default, the talk's forward Euler, p_{k+1} − p_k = R_k λ_k) or
            ``"trapezoidal"`` (½ (R_k + R_{k+1}) λ_k, the exact direction for a force
            fixed in the slider frame; see benchmarks/RESULTS.md, simulation study).
        contact_margin_m: distance the contact point keeps from both ends of a face (m;
            at most a quarter of the face's contact range). Plans pushing right at a
            corner are optimal on paper but slip off it in simulation (benchmarks/
            RESULTS.md, simulation study); one pusher radius keeps them executable.
        relaxation: products and sparsity of the SDP relaxation of face-contact modes.
        pose_moments: the relaxed graph carries, besides the slider pose
            (p_x, p_y, c, s) at the ends of each mode, its ten second moments
            (p_x², p_x p_y, …, s²), read off the face modes' moment blocks and passed
            through the non-collision modes. Without them consecutive face modes only
            agree on the mean pose at the knot they share, and each mode's relaxation
            may assume another spread of poses around it. Valid for every path (the
            moments of a real pose are its products). On the public instances, paired
            (benchmarks/results/compare_pose_moments.*): bound +1.4–2.8 % in median per
            slider (up to +15 %), mean gap box 22.9 → 19.2 %, T 19.2 → 14.9 %, relaxation
            ×1.25–1.32, end-to-end ×0.97–1.26. Without the position moments
            (p_x², p_x p_y, p_y²) most of the gain is lost (box 2: +2 % instead of +9 %).
        localize: bounded variables of the face modes whose *localizing matrices* tighten
            the relaxation (:mod:`contactplan.relax.localizing`): ``"contact_point"`` (the
            contact point a on the face, which enters every torque), ``"normal_force"``
            (each λ_n). For a ∈ [lo, hi] the moment block X of each knot pair is replaced
            by E[(a − lo) m mᵀ] ⪰ 0 and E[(hi − a) m mᵀ] ⪰ 0 (moments of degree 3), with
            the equalities multiplied by a. One push of the box with both end poses fixed:
            bound 5.10 → 6.18, the NLP's optimum 6.19; two pushes in a row
            (benchmarks/moment_study.py): gap 19.4 → 8.9 %. Paired on 100 public instances
            (benchmarks/results/compare_localize.*): bound +1.8–3.3 % in median per slider
            (up to 13 %), relaxation ×3, end-to-end ×2.1–2.8, mean gap box 18.9 → 15.9 %,
            sugar box 12.9 → 9.9 %, T 14.9 → 11.6 %. ``"normal_force"`` as well: box 0 and
            1 +6.9 / +4.9 % (contact point alone +6.6 / +3.4 %) at 6.5 times. ``None``
            (default): ``("contact_point",)`` where the tree is relaxed in branches
            (``branch_depth`` ≥ 1), else none (:func:`~contactplan.pushing.graph.localized_variables`).
        localize_lazily: where the tree is relaxed in branches, solve them without
            localizing first and then localize only those holding the least bound, until
            it is a localized one (:mod:`contactplan.pushing.branch_bounds`). The bound is
            the one of localizing every branch (each branch's bound only rises), at the
            cost of the 1–2 branches (box) whose plain bound lies below it. On the 120
            public instances (benchmarks/RESULTS.md): mean gap box 14.6 → 11.3 %, sugar
            box 9.8 → 7.1 %, relaxation +1.0–1.4 s; the T gets the bound of localizing its
            64 branches up front at 6.3 s instead of 13.9 s in median. False: localize
            every branch up front. The restrictions of the rounding stay in the plain
            branches (a localized one costs 4 times as much), so a plan's
            ``restriction_cost`` may lie below its lower bound.
        screening_tolerance: solver tolerance of the plain relaxation of the branches when
            they are then localized lazily: their bounds only rank them, and certify the
            branches never localized once lowered by 10 times this tolerance (box 1 and 5:
            at 1e-4 the plain relaxation takes 30 % less time, its bounds are at most 4e-4
            above those at 1e-6).
        localize_split: localize a branch as one graph per whole contact sequence it holds
            (:meth:`~contactplan.pushing.graph.BranchBuilder.sequences_of`) instead of as
            one graph: no flow can split between its sequences either. Box 0–3 and 13:
            bound +0.1–6.5 % over localizing whole branches, at 4–12 small graphs
            instead of 1–2 (localizing 0.8–2.4 s against 0.8–1.6 s); the flows of single
            sequences give the rounding less to choose from. Paired on the 40 box and sugar
            box instances (benchmarks/results/compare_localize_split.*): bound ×1.019 /
            ×1.009 in median, time ×1.03 / ×1.10, mean gap box 11.3 → 10.5 %, sugar box 7.1
            → 5.7 %, but 5 box plans dearer (the box's max gap 33.0 → 39.1 %).
        branch_depth: (``"tree"`` only) N ≥ 1: relax the tree as one graph per sequence of
            its first N contacts (:func:`~contactplan.pushing.graph.build_branches`);
            the lower bound is the least of the branches' bounds, at least the whole
            tree's, and rounding draws paths from the branches in the order of their
            bounds. No flow can split between the contact sequences of two branches, which
            raises the bound (box 0–3, N = 2: +1.1–4.8 %); the branches are small, solve
            faster than the tree and in parallel. 0: relax the tree as one graph.
        relaxation_threads: branches solved at the same time.
        solver: conic solver for the GCS relaxation and restrictions.
        num_paths: candidate paths drawn from the relaxed flows and rounded.
        nlp_solver: ``"snopt"`` (default) or ``"ipopt"`` for the final local polish.
        snopt_major_iterations: SNOPT's major iteration limit (its own default: 1000).
            Where SNOPT reaches it, it has usually stalled near a point it cannot
            certify to the optimality tolerance (up to 1.7 s on a box path) and IPOPT
            finishes the path. 400 against 1000 on the 40 box and sugar box instances,
            paired (benchmarks/results/compare_snopt.*): rounding ×0.91 / ×0.82 in
            median, no plan more expensive. 200 (default since session 11): on 24 box and
            sugar box instances run both ways the same plans, and the rounding of the
            slowest box plans 2.5–2.7 s → 1.4–1.6 s (an earlier A/B, before the sweep of
            ``refine_gap``, had one box plan 6 % more expensive).
        snopt_resumes: times SNOPT resumes a path from its last iterate after stopping at
            ``snopt_major_iterations`` (while the path's restriction cost is below the best
            plan's), before IPOPT retries it from the restriction. A resume restarts
            SNOPT's quasi-Newton model, which often ends the stall: box 1's path of faces
            3, 0, 1 converges in 4 × 200 iterations (0.6 s) to 25.93, where 1000 iterations
            in one go stall at 25.92 and IPOPT needs 800 (its 500 as fallback do not suffice).
            Full run against none: the same bounds, box 1 and triangle 59 cheaper (−4 / −7 %),
            13 plans dearer by 0.01–0.7 %, end to end ×0.93–0.95 per instance in median
            (benchmarks/results/compare_snopt_resumes.*). 0: IPOPT at once.
        rounding_threads: convex restrictions and local SNOPT NLPs solved at the same time
            (Drake's SolveInParallel; :func:`~contactplan.gcs.shortest_path.restrict_all`);
            IPOPT, whose MUMPS is not thread-safe, solves one at a time.
        exclusion_rounds: when no sampled path rounds to a valid plan, times the
            relaxation is solved again without the last contacts of the paths tried.
        improvement_rounds: when the plan found has a gap above ``improvement_gap``,
            times the relaxation is solved again without the last contacts of every
            path tried so far, and the new paths rounded (a cheaper valid plan replaces
            the current one; the lower bound stays the first relaxation's).
        improvement_gap: gap (cost − bound) / bound above which improvement rounds run
            (0.35: on the public instances a round pays off on the T and the convex
            sliders and rarely on the box, whose median time it would push past 5 s at
            0.2; see benchmarks/RESULTS.md).
        refine_gap: gap (cost − bound) / bound above which, after the rounding, the
            branches holding the least bound are localized again per whole contact
            sequence with ``refine_sectors`` arcs of the heading at the joints, until the
            least bound is such a part's
            (:func:`~contactplan.pushing.branch_bounds.refine_branches`; where the
            branches are localized lazily), and then the likeliest untried path of every
            part whose bound lies below the plan's cost is rounded. The time goes where
            the certificate is weak: see benchmarks/RESULTS.md for what it gains and
            costs. None: neither.
        refine_sectors: in that refinement, the first contact's going vertex and every
            last contact after another one are copied once per arc of the slider's
            heading at their joint with the next (previous) contact, the arcs splitting
            evenly the headings one push can reach from the start (goal) heading
            (:meth:`~contactplan.pushing.graph.BranchBuilder.build`). The relaxation of
            the disjunction is tighter than one relaxation of the whole range: two
            pushes with large turns lose what one relaxation of the joint's pose cannot
            see (benchmarks/moment_study.py). 1: no copies.
        path_bound_max_paths: 0 (default): the plan's lower bound is the GCS
            relaxation's. N > 0: when the graph has at most N source–target paths, the
            convex restriction of every path is solved as well and the least of their
            costs becomes the lower bound -- the tightest the per-mode SDPs certify,
            above the relaxation's by what relaxing the path choice loses. One
            restriction per path (~50–60 ms): the box's tree has 130–270 paths, the T's
            thousands (see benchmarks/RESULTS.md, bound study).
        pusher_speed_mps: nominal pusher speed used to time the knots (m/s).
        seed: seed of the randomized path sampling.
    """

    physics: PhysicsConfig = field(default_factory=PhysicsConfig)
    costs: CostConfig = field(default_factory=CostConfig)
    knots_face: int = 3
    free_steps: int = 2
    graph_layout: str = "tree"
    max_contacts: int | None = None
    max_histories: int = 128
    route_slack: int = 1
    workspace_m: float = 0.6
    max_step_rotation_rad: float = math.pi / 3
    max_step_translation_m: float = 0.2
    contact_margin_m: float = 0.015
    integration: str = "euler"
    relaxation: RelaxationOptions = field(default_factory=RelaxationOptions)
    pose_moments: bool = True
    localize: tuple[str, ...] | None = None
    localize_lazily: bool = True
    screening_tolerance: float = 1e-4
    localize_split: bool = False
    branch_depth: int = 2
    relaxation_threads: int = 2
    solver: SolverChoice = field(default_factory=SolverChoice)
    num_paths: int = 5
    nlp_solver: str = "snopt"
    snopt_major_iterations: int = 200
    snopt_resumes: int = 4
    rounding_threads: int = 2
    exclusion_rounds: int = 3
    improvement_rounds: int = 1
    improvement_gap: float = 0.35
    refine_gap: float | None = 0.1
    refine_sectors: int = 2
    path_bound_max_paths: int = 0
    pusher_speed_mps: float = 0.1
    seed: int = 0

    def __post_init__(self) -> None:
        for name, low in (("knots_face", 2), ("free_steps", 1), ("max_contacts", 1), ("max_histories", 1), ("route_slack", 0), ("rounding_threads", 1), ("relaxation_threads", 1), ("branch_depth", 0), ("exclusion_rounds", 0), ("improvement_rounds", 0), ("path_bound_max_paths", 0), ("snopt_major_iterations", 1), ("snopt_resumes", 0), ("refine_sectors", 1)):
            value = getattr(self, name)
            if name == "max_contacts" and value is None:
                continue
            if not isinstance(value, int) or value < low:
                raise InputError(f"PushingConfig.{name} must be an integer ≥ {low}; got {value!r}.")
        if self.graph_layout not in ("tree", "layered", "exits", "regions"):
            raise InputError(
                f"PushingConfig.graph_layout must be one of tree, layered, exits, regions; got {self.graph_layout!r}."
            )
        if self.localize is not None:
            localize = tuple(self.localize)
            unknown = [k for k in localize if k not in LOCALIZABLE]
            if unknown or len(set(localize)) != len(localize):
                raise InputError(
                    f"PushingConfig.localize must name distinct variables among {', '.join(LOCALIZABLE)}; got {self.localize!r}."
                )
            object.__setattr__(self, "localize", localize)
        if not isinstance(self.num_paths, int) or self.num_paths < 1:
            raise InputError(f"PushingConfig.num_paths must be an integer ≥ 1; got {self.num_paths!r}.")
        _positive(
            "PushingConfig",
            workspace_m=self.workspace_m,
            max_step_translation_m=self.max_step_translation_m,
            pusher_speed_mps=self.pusher_speed_mps,
            screening_tolerance=self.screening_tolerance,
        )
        if not (isinstance(self.contact_margin_m, (int, float)) and math.isfinite(self.contact_margin_m) and self.contact_margin_m >= 0):
            raise InputError(f"PushingConfig.contact_margin_m must be a non-negative finite number; got {self.contact_margin_m!r}.")
        if not (0 < self.max_step_rotation_rad < math.pi / 2):
            raise InputError(
                f"PushingConfig.max_step_rotation_rad must lie in (0, π/2); got {self.max_step_rotation_rad!r}."
            )
        if not (isinstance(self.improvement_gap, (int, float)) and math.isfinite(self.improvement_gap) and self.improvement_gap >= 0):
            raise InputError(f"PushingConfig.improvement_gap must be a non-negative finite number; got {self.improvement_gap!r}.")
        if self.refine_gap is not None and not (isinstance(self.refine_gap, (int, float)) and math.isfinite(self.refine_gap) and self.refine_gap >= 0):
            raise InputError(f"PushingConfig.refine_gap must be None or a non-negative finite number; got {self.refine_gap!r}.")
        if self.integration not in ("euler", "trapezoidal"):
            raise InputError(f"PushingConfig.integration must be 'euler' or 'trapezoidal'; got {self.integration!r}.")
        if self.nlp_solver not in ("snopt", "ipopt"):
            raise InputError(f"PushingConfig.nlp_solver must be 'snopt' or 'ipopt'; got {self.nlp_solver!r}.")
