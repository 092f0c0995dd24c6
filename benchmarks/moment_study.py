"""Where the per-path SDP loses: two pushes in a row, relaxed at three strengths.

A *chain* is two sticking face contacts of the box, back to back: the slider starts at
the origin (θ = 0), the first contact turns it by ``turn_1`` pushing face ``face_1`` at the
fraction ``at_1`` of its contact range, the second by ``turn_2`` on ``face_2``; the goal is
where that forward simulation ends, so the chain is feasible by construction. The pusher's
free motion between the two contacts is left out (it is convex and does not touch the
slider pose). Each chain is the QCQP the planner writes for two face modes (3 knots
each, with the redundant SO(2) constraints), joined at the shared knot by equal poses, and
is solved six ways:

* ``mean link`` — each mode's Shor + RLT relaxation (one block per knot pair), the two
  joined by their first moments only: what the relaxed graph does without
  ``BuildOptions.pose_moments``;
* ``pose moments`` — the same plus one block over the joint's poses, so the second moments
  of the pose agree across the joint: what ``pose_moments`` does;
* ``sectors`` (``--sectors S``, default 3) — ``pose moments`` once per arc of the joint's
  heading: [−T, T] around the start heading (T = 120°, the most two steps can turn) cut into
  S equal arcs, each imposed by its chord cos θ_mid c + sin θ_mid s ≥ cos(half width) in
  both modes before relaxing; the bound is the least over the arcs. A disjunction the
  degree-2 relaxation cannot express: it measures how much of the gap is the spread of the
  joint's heading;
* ``localized`` — ``pose moments`` with the localizing matrices of the contact point of
  each mode (``BuildOptions.localize``, :mod:`contactplan.relax.localizing`): moments of
  degree 3 in which the contact point and the force cannot come apart;
* ``degree 4`` (``--degree4``, minutes per chain) — the sparse second Lasserre level on
  the same blocks: moments up to degree 4, every constraint multiplied into them
  (localizing blocks of the linear inequalities, equalities times all monomials of degree
  ≤ 2, pairwise products of the linear inequalities);
* ``NLP`` — SNOPT from ``--starts`` random points, on the QCQP with and without the
  redundant constraints: the best local optimum found (an upper bound on the optimum).

Writes ``benchmarks/results/moment_study.{json,csv,md,png}``.

Usage::

    python benchmarks/moment_study.py [--degree4] [--starts 100] [--sectors 3] [--chains 2 4]
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import itertools
import json
import logging
import math
import sys
import time
from pathlib import Path

import numpy as np

from runinfo import percent, run_meta, save_figure, setup_run

HERE = Path(__file__).resolve().parent
CHAINS = (
    # (face_1, turn_1 rad, at_1), (face_2, turn_2 rad, at_2)
    ((0, 1.0, 0.9), (1, 1.0, 0.9)),
    ((0, 1.5, 0.9), (2, -1.0, 0.2)),
    ((0, 0.8, 0.8), (1, -1.5, 0.1)),
    ((3, 2.0, 0.95), (0, 1.5, 0.9)),
)
log = logging.getLogger("moment_study")


def _push(mode, at: float, turn: float, p_WS: np.ndarray, theta: float) -> tuple[np.ndarray, float]:
    """Forward-simulate one contact of ``mode`` turning the slider by ``turn`` in equal steps."""
    from contactplan.pushing.geometry import rotation_matrix

    lo, hi = mode.contact_range
    r = mode.contact_point(lo + at * (hi - lo))
    lam = np.array([1.0, 0.05])
    f = mode.force_in_slider_frame(lam)
    lam = lam * math.sin(turn / (mode.num_knots - 1)) / (r[0] * f[1] - r[1] * f[0])
    f = mode.force_in_slider_frame(lam)
    for _ in range(mode.num_knots - 1):
        c, s = math.cos(theta), math.sin(theta)
        p_WS = p_WS + rotation_matrix(c, s) @ f
        theta += math.asin(r[0] * f[1] - r[1] * f[0])
    return p_WS, theta


def build_chain(spec, redundant: bool = True, with_modes: bool = False):
    """The chain's QCQP, its variable groups and the joint's pose variables (and, with
    ``with_modes``, the (mode, variables) of both pushes).

    ``redundant`` adds the constraints implied on SO(2) (as the planner's relaxation
    does); the NLP is solved without them as well, since they change SNOPT's path.
    """
    from pydrake.solvers import MathematicalProgram

    from contactplan.pushing.geometry import standard_slider
    from contactplan.pushing.graph import face_modes
    from contactplan.pushing.problem import PushingProblem

    modes = face_modes(PushingProblem(standard_slider("box"), [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]))
    (f1, turn1, at1), (f2, turn2, at2) = spec
    p_WS, theta = _push(modes[f1], at1, turn1, np.zeros(2), 0.0)
    p_WS, theta = _push(modes[f2], at2, turn2, p_WS, theta)
    first = dataclasses.replace(modes[f1], name="m1", first_pose=(0.0, 0.0, 1.0, 0.0))
    second = dataclasses.replace(modes[f2], name="m2", last_pose=(p_WS[0], p_WS[1], math.cos(theta), math.sin(theta)))
    prog = MathematicalProgram()
    v1, v2 = first.add_to(prog, redundant=redundant), second.add_to(prog, redundant=redundant)
    end = (*v1.p[-1], v1.c[-1], v1.s[-1])
    start = (*v2.p[0], v2.c[0], v2.s[0])
    for a, b in zip(end, start):
        prog.AddLinearEqualityConstraint(a - b, 0.0)
    chain = prog, first.groups(v1) + second.groups(v2), [*end, *start]
    return (*chain, [(first, v1), (second, v2)]) if with_modes else chain


def shor(prog, groups) -> tuple[float, float]:
    """The planner's degree-2 relaxation (Shor + all products, one block per group)."""
    from pydrake.solvers import ClarabelSolver

    from contactplan.relax.relaxation import RelaxationOptions, relax

    relaxed = relax(prog, groups, RelaxationOptions()).program
    started = time.perf_counter()
    result = ClarabelSolver().Solve(relaxed)
    return (result.get_optimal_cost() if result.is_success() else math.nan), time.perf_counter() - started


def localized(spec) -> tuple[float, float]:
    """``pose moments`` with the contact points of both modes localized (docstring)."""
    from pydrake.solvers import ClarabelSolver

    from contactplan.relax.localizing import localize_bounded
    from contactplan.relax.relaxation import RelaxationOptions, relax

    prog, groups, joint, modes = build_chain(spec, with_modes=True)
    relaxation = relax(prog, groups + [joint], RelaxationOptions())
    for mode, variables in modes:
        localize_bounded(relaxation, variables.a, *mode.contact_range)
    started = time.perf_counter()
    result = ClarabelSolver().Solve(relaxation.program)
    return (result.get_optimal_cost() if result.is_success() else math.nan), time.perf_counter() - started


def sectors(spec, count: int) -> tuple[float, float]:
    """Least ``pose moments`` bound over ``count`` arcs of the joint's heading (docstring)."""
    reach = 2 * math.pi / 3
    edges = np.linspace(-reach, reach, count + 1)
    bounds, seconds = [], 0.0
    for a, b in zip(edges[:-1], edges[1:]):
        prog, groups, joint = build_chain(spec)
        mid, half = 0.5 * (a + b), 0.5 * (b - a)
        for c, s in ((joint[2], joint[3]), (joint[6], joint[7])):
            prog.AddLinearConstraint(math.cos(mid) * c + math.sin(mid) * s >= math.cos(half))
        bound, elapsed = shor(prog, groups + [joint])
        bounds.append(bound)
        seconds += elapsed
    feasible = [b for b in bounds if math.isfinite(b)]
    return (min(feasible) if feasible else math.nan), seconds


def _polynomials(prog):
    """Constraints (equalities, inequalities ≥ 0) and cost of ``prog`` as pydrake Polynomials."""
    from pydrake.symbolic import Expression, Polynomial

    def expression(value):
        return value if isinstance(value, Expression) else Expression(float(value))

    equalities, inequalities = [], []
    for binding in prog.GetAllConstraints():
        e = binding.evaluator()
        values = e.Eval(binding.variables())
        for value, lb, ub in zip(values, e.lower_bound(), e.upper_bound()):
            value = expression(value)
            if lb == ub:
                equalities.append(Polynomial(value - lb))
                continue
            if np.isfinite(lb):
                inequalities.append(Polynomial(value - lb))
            if np.isfinite(ub):
                inequalities.append(Polynomial(ub - value))
    cost = Polynomial(Expression(0.0))
    for binding in prog.GetAllCosts():
        if len(binding.variables()) == 0:
            cost += Polynomial(Expression(float(binding.evaluator().b())))
        else:
            cost += Polynomial(expression(binding.evaluator().Eval(binding.variables())[0]))
    return equalities, inequalities, cost


def degree4(prog, groups) -> tuple[float, float]:
    """The sparse second Lasserre level of ``prog`` on ``groups`` (see the module docstring)."""
    from pydrake.solvers import ClarabelSolver, MathematicalProgram
    from pydrake.symbolic import Expression

    x = prog.decision_variables()
    n = len(x)
    index = {v.get_id(): i for i, v in enumerate(x)}
    cliques = [sorted(index[v.get_id()] for v in g) for g in groups]
    equalities, inequalities, cost = _polynomials(prog)
    relaxed = MathematicalProgram()
    moments: dict[tuple[int, ...], object] = {}

    def moment(e: tuple[int, ...]):
        if sum(e) == 0:
            return 1.0
        if e not in moments:
            moments[e] = relaxed.NewContinuousVariables(1, "y")[0]
        return moments[e]

    def exponent(monomial) -> tuple[int, ...]:
        e = [0] * n
        for var, power in monomial.get_powers().items():
            e[index[var.get_id()]] += power
        return tuple(e)

    def add(a, b):
        return tuple(i + j for i, j in zip(a, b))

    def riesz(poly, shift=None):
        """L(poly · x^shift): the polynomial as a linear expression in the moments."""
        out = Expression(0.0)
        for monomial, coef in poly.monomial_to_coefficient_map().items():
            e = exponent(monomial) if shift is None else add(exponent(monomial), shift)
            out += float(coef.Evaluate()) * moment(e)
        return out

    def basis(clique, degree):
        out = []
        for d in range(degree + 1):
            for combo in itertools.combinations_with_replacement(clique, d):
                e = [0] * n
                for i in combo:
                    e[i] += 1
                out.append(tuple(e))
        return out

    def home(poly) -> int:
        support = {index[v.get_id()] for v in poly.indeterminates()}
        return next(k for k, c in enumerate(cliques) if support <= set(c))

    for clique in cliques:
        b = basis(clique, 2)
        relaxed.AddPositiveSemidefiniteConstraint(np.array([[Expression(moment(add(u, v))) for v in b] for u in b]))
    for h in equalities:
        k = home(h)
        for e in basis(cliques[k], 4 - h.TotalDegree()):
            relaxed.AddLinearEqualityConstraint(riesz(h, e), 0.0)
    linear = {k: [] for k in range(len(cliques))}
    for g in inequalities:
        k = home(g)
        if g.TotalDegree() <= 1:
            linear[k].append(g)
            b = basis(cliques[k], 1)
            relaxed.AddPositiveSemidefiniteConstraint(np.array([[riesz(g, add(u, v)) for v in b] for u in b]))
        else:
            relaxed.AddLinearConstraint(riesz(g) >= 0)
    for gs in linear.values():
        for g1, g2 in itertools.combinations(gs, 2):
            relaxed.AddLinearConstraint(riesz(g1 * g2) >= 0)
    relaxed.AddLinearCost(riesz(cost))
    started = time.perf_counter()
    result = ClarabelSolver().Solve(relaxed)
    return (result.get_optimal_cost() if result.is_success() else math.nan), time.perf_counter() - started


def best_local(prog, starts: int, seed: int = 0) -> tuple[float, float]:
    """Least cost SNOPT reaches from ``starts`` random points in the variable bounds."""
    from pydrake.solvers import SnoptSolver

    rng = np.random.default_rng(seed)
    x = prog.decision_variables()
    lo, hi = np.full(len(x), -3.0), np.full(len(x), 3.0)
    for binding in prog.bounding_box_constraints():
        idx = prog.FindDecisionVariableIndices(binding.variables())
        lo[idx] = np.maximum(lo[idx], binding.evaluator().lower_bound())
        hi[idx] = np.minimum(hi[idx], binding.evaluator().upper_bound())
    best, started, snopt = math.inf, time.perf_counter(), SnoptSolver()
    for _ in range(starts):
        result = snopt.Solve(prog, lo + (hi - lo) * rng.random(len(x)))
        if result.is_success():
            best = min(best, result.get_optimal_cost())
    return best, time.perf_counter() - started


def gap(cost: float, bound: float) -> float:
    return (cost - bound) / bound if math.isfinite(cost) and math.isfinite(bound) else math.nan


def run(spec, starts: int, with_degree4: bool, sector_count: int = 3) -> dict:
    prog, groups, joint = build_chain(spec)
    (f1, t1, _), (f2, t2, _) = spec
    entry = {"faces": [f1, f2], "turns_rad": [t1, t2], "variables": len(prog.decision_variables())}
    entry["mean_link"], entry["mean_link_s"] = shor(prog, groups)
    entry["pose_moments"], entry["pose_moments_s"] = shor(prog, groups + [joint])
    entry["localized"], entry["localized_s"] = localized(spec)
    entry["sectors"], entry["sectors_s"] = sectors(spec, sector_count) if sector_count > 1 else (math.nan, math.nan)
    entry["degree4"], entry["degree4_s"] = degree4(prog, groups + [joint]) if with_degree4 else (math.nan, math.nan)
    local = [best_local(program, starts) for program in (prog, build_chain(spec, redundant=False)[0])]
    entry["nlp"], entry["nlp_s"] = min(c for c, _ in local), sum(t for _, t in local)
    for key in ("mean_link", "pose_moments", "localized", "sectors", "degree4"):
        entry[f"gap_{key}"] = gap(entry["nlp"], entry[key])
    return entry


def _bound(value: float, seconds: float, time_format: str) -> str:
    return f"{value:.4f} ({seconds:{time_format}})" if math.isfinite(value) else "not solved" if math.isfinite(seconds) else "not run"


def markdown(entries: list[dict]) -> str:
    lines = [
        "| faces | turns (rad) | mean link L (s) | pose moments L (s) | localized L (s) | sectors L (s) | degree 4 L (s) "
        "| NLP best | gap: mean link | pose moments | localized | sectors | degree 4 |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for e in entries:
        lines.append(
            f"| {e['faces'][0]} → {e['faces'][1]} | {e['turns_rad'][0]:+.1f}, {e['turns_rad'][1]:+.1f} "
            f"| {e['mean_link']:.4f} ({e['mean_link_s']:.2f}) | {e['pose_moments']:.4f} ({e['pose_moments_s']:.2f}) "
            f"| {_bound(e['localized'], e['localized_s'], '.2f')} | {_bound(e['sectors'], e['sectors_s'], '.2f')} | {_bound(e['degree4'], e['degree4_s'], '.0f')} | {e['nlp']:.4f} "
            f"| {percent(e['gap_mean_link'])} | {percent(e['gap_pose_moments'])} | {percent(e['gap_localized'])} "
            f"| {percent(e['gap_sectors'])} "
            f"| {percent(e['gap_degree4'])} |"
        )
    return "\n".join(lines) + "\n"


def plot(entries: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4))
    width = 0.16
    labels = [f"{e['faces'][0]}→{e['faces'][1]}\n{e['turns_rad'][0]:+.1f}, {e['turns_rad'][1]:+.1f} rad" for e in entries]
    series = (
        ("mean_link", "mean link"), ("pose_moments", "pose moments"), ("localized", "localized contact point"),
        ("sectors", "heading sectors"), ("degree4", "degree 4"),
    )
    for k, (key, name) in enumerate(series):
        values = [100 * e[f"gap_{key}"] for e in entries]
        if not any(math.isfinite(v) for v in values):
            continue
        ax.bar(np.arange(len(entries)) + (k - 2) * width, values, width, label=name)
    ax.set_xticks(np.arange(len(entries)), labels)
    ax.set_ylabel("gap to the best local optimum (%)")
    ax.set_title("two pushes in a row: relaxation strength against the gap")
    ax.legend()
    ax.grid(alpha=0.3, axis="y")
    save_figure(fig, path)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--degree4", action="store_true", help="also solve the degree-4 relaxation (minutes per chain)")
    parser.add_argument("--starts", type=int, default=100, help="random SNOPT starts per chain")
    parser.add_argument("--sectors", type=int, default=3, help="arcs of the joint's heading (1: skip that relaxation)")
    parser.add_argument("--chains", type=int, nargs="*", default=None, help=f"chain numbers 1..{len(CHAINS)} (default all)")
    parser.add_argument("--out-dir", type=Path, default=HERE / "results")
    parser.add_argument("--tag", default="moment_study")
    args = parser.parse_args(argv)
    setup_run()
    logging.getLogger("drake").setLevel(logging.WARNING)
    started = time.time()
    chosen = [CHAINS[n - 1] for n in (args.chains or range(1, len(CHAINS) + 1))]
    entries = []
    for n, spec in enumerate(chosen, 1):
        log.info("chain %d/%d: faces %d -> %d", n, len(chosen), spec[0][0], spec[1][0])
        entries.append(run(spec, args.starts, args.degree4, args.sectors))
        e = entries[-1]
        log.info(
            "  mean link %.4f, pose moments %.4f, localized %.4f, sectors %.4f, degree 4 %.4f, NLP %.4f",
            e["mean_link"], e["pose_moments"], e["localized"], e["sectors"], e["degree4"], e["nlp"],
        )
    meta = run_meta(argv, 1, started)
    meta.update(chains=[list(c) for c in chosen], starts=args.starts, sectors=args.sectors)
    stem = args.out_dir / args.tag
    stem.parent.mkdir(parents=True, exist_ok=True)
    stem.with_suffix(".json").write_text(json.dumps({"meta": meta, "entries": entries}, indent=1, default=float))
    keys = list(entries[0])
    with open(stem.with_suffix(".csv"), "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(keys)
        writer.writerows([[e[k] for k in keys] for e in entries])
    table = markdown(entries)
    stem.with_suffix(".md").write_text(
        f"# Two pushes in a row: relaxation strength\n\nRun {meta['date']} on {meta['machine']}, drake {meta['drake']}, "
        f"wall time {meta['wall_time_s']:.0f} s.\n\nCommand: `{meta['command']}`\n\nSee the docstring of "
        "`benchmarks/moment_study.py` for the chains and the relaxations; times in seconds (Clarabel).\n\n" + table
    )
    plot(entries, stem.with_suffix(".png"))
    print(table)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
