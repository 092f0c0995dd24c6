"""Options of the planar pushing planner: what is planned, and how each stage runs.

:class:`PhysicsConfig`, :class:`CostConfig` and :class:`ModelOptions` define the problem (and
so the problem class a lower bound certifies, stated in every plan's ``certificate``); the
stages of :mod:`contactplan.pushing.planner` read one options class each:
:class:`BuildOptions` (build), :class:`RelaxOptions` (relax), :class:`RoundOptions` (round),
:class:`RefineOptions` (refine), :class:`CertifyOptions` (certify). The conic solver and the
number of solves run at the same time are shared by every stage. Defaults that depend on
other options are resolved here, when the options are made; the one that depends on the
slider (the automatic ``max_contacts``) by :class:`~contactplan.pushing.problem.PushingProblem`.
Measurements behind the defaults are in ``benchmarks/RESULTS.md``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Literal

from contactplan.pushing.validation import in_open_interval, integer_at_least, non_negative, one_of, positive
from contactplan.relax.nlp import NLP_SOLVERS, NlpSolverName
from contactplan.relax.relaxation import RelaxationOptions
from contactplan.relax.solvers import SolverChoice

Integration = Literal["euler", "trapezoidal"]
Localize = Literal["lazily", "all", "none"]


@dataclass(frozen=True)
class PhysicsConfig:
    """Physical parameters.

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
        for name, value in asdict(self).items():
            positive("PhysicsConfig", name, value)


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
            non_negative("CostConfig", name, value)


@dataclass(frozen=True)
class ModelOptions:
    """The discretization and limits of the planned motion: with physics and costs, the
    problem class every lower bound certifies.

    Attributes:
        knots_per_contact: knot points per face-contact mode (≥ 2).
        free_steps: straight pusher steps per collision-free region in non-collision modes.
        max_contacts: face contacts a plan may make. None: the largest K ≤ 3 whose tree of
            contact histories, Σ_{k ≤ K} F (F − 1)^{k−1} for F touchable faces, has at most
            ``max_histories`` histories, and at least 2 (one contact reaches few goals; resolved
            per slider by the problem).
        max_histories: size limit of the automatic ``max_contacts``.
        route_slack: regions a pusher route may have beyond the fewest needed to go around
            the slider. None: 1, or 0 where the graph with 1 would have more than
            ``auto_slack_edges`` edges (sliders with many faces, whose regions overlap so
            that the routes multiply; resolved per problem).
        auto_slack_edges: size limit of the automatic ``route_slack``.
        workspace_m: side of the square workspace centred at the origin (m).
        max_step_rotation_rad: largest slider rotation between two knots (rad, in (0, π/2)).
        max_step_translation_m: largest slider translation between two knots (m).
        contact_margin_m: distance the contact point keeps from both ends of a face (m; at
            most a quarter of the face's contact range).
        integration: how a face-contact step maps the force to the displacement: ``"euler"``,
            p_{k+1} − p_k = R_k λ_k, or ``"trapezoidal"``, ½ (R_k + R_{k+1}) λ_k (the chord of
            a push with a force fixed in the slider frame).
        pusher_speed_mps: nominal pusher speed that times the knots (m/s).
    """

    knots_per_contact: int = 3
    free_steps: int = 2
    max_contacts: int | None = None
    max_histories: int = 128
    route_slack: int | None = None
    auto_slack_edges: int = 20_000
    workspace_m: float = 0.6
    max_step_rotation_rad: float = math.pi / 3
    max_step_translation_m: float = 0.2
    contact_margin_m: float = 0.015
    integration: Integration = "euler"
    pusher_speed_mps: float = 0.1

    def __post_init__(self) -> None:
        owner = "ModelOptions"
        integer_at_least(owner, "knots_per_contact", self.knots_per_contact, 2)
        integer_at_least(owner, "free_steps", self.free_steps, 1)
        integer_at_least(owner, "max_contacts", self.max_contacts, 1, optional=True)
        integer_at_least(owner, "max_histories", self.max_histories, 1)
        integer_at_least(owner, "route_slack", self.route_slack, 0, optional=True)
        integer_at_least(owner, "auto_slack_edges", self.auto_slack_edges, 1)
        for name in ("workspace_m", "max_step_translation_m", "pusher_speed_mps"):
            positive(owner, name, getattr(self, name))
        non_negative(owner, "contact_margin_m", self.contact_margin_m)
        in_open_interval(owner, "max_step_rotation_rad", self.max_step_rotation_rad, 0.0, math.pi / 2, "(0, π/2)")
        one_of(owner, "integration", self.integration, ("euler", "trapezoidal"))


@dataclass(frozen=True)
class SizeLimits:
    """Largest graph the build stage makes (:func:`~contactplan.pushing.size.check_size`):
    above any limit the problem is refused before anything is built. None: no limit. The
    defaults admit every public slider and regular polygons up to 16 faces (at most 1.2 GB
    predicted) and refuse, e.g., a 24-gon (7.9 GB predicted) and a 40-gon.

    Attributes:
        max_psd_blocks: PSD blocks the relaxation solves (face blocks times their copies).
        max_edges: edges of all graphs together.
        max_memory_gb: predicted peak memory (GB).
        max_time_s: predicted build + relax time (s).
    """

    max_psd_blocks: int | None = 10_000
    max_edges: int | None = None
    max_memory_gb: float | None = 4.0
    max_time_s: float | None = None

    def __post_init__(self) -> None:
        integer_at_least("SizeLimits", "max_psd_blocks", self.max_psd_blocks, 1, optional=True)
        integer_at_least("SizeLimits", "max_edges", self.max_edges, 1, optional=True)
        for name in ("max_memory_gb", "max_time_s"):
            if getattr(self, name) is not None:
                positive("SizeLimits", name, getattr(self, name))


@dataclass(frozen=True)
class BuildOptions:
    """How the graph of relaxed modes is built (:func:`~contactplan.pushing.build.build`).

    Attributes:
        branch_depth: N ≥ 1: one graph per sequence of the first N contacts (the tree's
            branches); 0: the whole tree as one graph.
        relaxation: products and sparsity of the SDP relaxation of face-contact modes.
        pose_moments: the ports carry the ten second moments of the slider pose
            (p_x², p_x p_y, …, s²) besides the pose, so consecutive modes agree on them.
        localize: the localizing matrices of the contact point (moments of degree 3,
            :mod:`contactplan.relax.localizing`): ``"lazily"`` in the branches holding the
            least bound (:mod:`contactplan.pushing.bounds`), ``"all"`` in every face
            mode up front, ``"none"``. On the whole tree (``branch_depth`` 0) ``"lazily"``
            resolves to ``"none"``.
        limits: the largest graph built; larger ones are refused before building.
    """

    branch_depth: int = 2
    relaxation: RelaxationOptions = field(default_factory=RelaxationOptions)
    pose_moments: bool = True
    localize: Localize = "lazily"
    limits: SizeLimits = field(default_factory=SizeLimits)

    def __post_init__(self) -> None:
        integer_at_least("BuildOptions", "branch_depth", self.branch_depth, 0)
        one_of("BuildOptions", "localize", self.localize, ("lazily", "all", "none"))
        if self.branch_depth == 0 and self.localize == "lazily":
            object.__setattr__(self, "localize", "none")


@dataclass(frozen=True)
class RelaxOptions:
    """How the branches are relaxed (:func:`~contactplan.pushing.bounds.relax`).

    Attributes:
        screening_tolerance: solver tolerance of the first, plain relaxation of the branches
            when they are localized lazily (it only ranks them); a branch declared infeasible
            at it is solved again at the solver's own tolerance before it is dropped.
    """

    screening_tolerance: float = 1e-4

    def __post_init__(self) -> None:
        positive("RelaxOptions", "screening_tolerance", self.screening_tolerance)


@dataclass(frozen=True)
class RoundOptions:
    """How plans are drawn from the relaxation (:func:`~contactplan.pushing.rounding.round_plan`).

    Attributes:
        num_paths: paths drawn from the relaxed flows per round (4 times as many in the
            second round when none of the first rounds).
        nlp_solver: the local solver of the final polish, ``"snopt"`` or ``"ipopt"`` (the
            other one is the fallback).
        snopt_major_iterations: SNOPT's major iteration limit per solve.
        snopt_resumes: times SNOPT resumes a path from its last iterate after stopping at
            that limit, before the fallback retries it.
        exclusion_rounds: when no drawn path rounds to a valid plan, times the relaxation is
            solved again without the last contacts of the paths tried.
        improvement_rounds: times the same is done while the plan's gap exceeds
            ``improvement_gap`` (a cheaper valid plan replaces the one in hand).
        improvement_gap: gap (cost − bound) / bound above which improvement rounds run.
        seed: seed of the randomized path sampling.
    """

    num_paths: int = 5
    nlp_solver: NlpSolverName = "snopt"
    snopt_major_iterations: int = 200
    snopt_resumes: int = 4
    exclusion_rounds: int = 3
    improvement_rounds: int = 1
    improvement_gap: float = 0.35
    seed: int = 0

    def __post_init__(self) -> None:
        owner = "RoundOptions"
        integer_at_least(owner, "num_paths", self.num_paths, 1)
        one_of(owner, "nlp_solver", self.nlp_solver, NLP_SOLVERS)
        integer_at_least(owner, "snopt_major_iterations", self.snopt_major_iterations, 1)
        for name in ("snopt_resumes", "exclusion_rounds", "improvement_rounds", "seed"):
            integer_at_least(owner, name, getattr(self, name), 0)
        non_negative(owner, "improvement_gap", self.improvement_gap)


@dataclass(frozen=True)
class RefineOptions:
    """When and how a weak certificate is refined (:func:`~contactplan.pushing.refine.refine`).

    Attributes:
        gap: gap above which, after the rounding, the parts holding the least bound are
            relaxed again per whole contact sequence with the heading split at the joints,
            and one path of every part whose bound lies below the plan's cost is rounded.
            None: never.
        sectors: arcs of the heading at a joint (1: no split).
    """

    gap: float | None = 0.1
    sectors: int = 2

    def __post_init__(self) -> None:
        non_negative("RefineOptions", "gap", self.gap, optional=True)
        integer_at_least("RefineOptions", "sectors", self.sectors, 1)


@dataclass(frozen=True)
class CertifyOptions:
    """How the final bound is certified (:func:`~contactplan.pushing.certify.certify`).

    Attributes:
        path_bound_max_paths: N > 0: when the graphs hold at most N source–target paths,
            the convex restriction of every path is solved and the least of their costs
            (at least the relaxation's bound) becomes the bound. 0: never.
    """

    path_bound_max_paths: int = 0

    def __post_init__(self) -> None:
        integer_at_least("CertifyOptions", "path_bound_max_paths", self.path_bound_max_paths, 0)


@dataclass(frozen=True)
class PushingConfig:
    """Everything the pushing planner needs besides the slider and the poses.

    Attributes:
        physics, costs, model: the problem (see the module docstring).
        solver: conic solver of every relaxation and restriction.
        threads: programs solved at the same time (relaxations of branches, restrictions,
            SNOPT polishes; IPOPT always one at a time).
        build, relax, round, refine, certify: the stages' options.
    """

    physics: PhysicsConfig = field(default_factory=PhysicsConfig)
    costs: CostConfig = field(default_factory=CostConfig)
    model: ModelOptions = field(default_factory=ModelOptions)
    solver: SolverChoice = field(default_factory=SolverChoice)
    threads: int = 2
    build: BuildOptions = field(default_factory=BuildOptions)
    relax: RelaxOptions = field(default_factory=RelaxOptions)
    round: RoundOptions = field(default_factory=RoundOptions)
    refine: RefineOptions = field(default_factory=RefineOptions)
    certify: CertifyOptions = field(default_factory=CertifyOptions)

    def __post_init__(self) -> None:
        integer_at_least("PushingConfig", "threads", self.threads, 1)
