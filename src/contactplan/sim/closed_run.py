"""The closed loop's run: the plan in execution, its re-solves, replans, and the control loop.

:class:`ClosedLoopRun` steps the simulation one control period at a time: it swaps in a plan
solved again from the measured state once its latency budget has passed, asks for such a
solve after a contact that another follows and every ``resolve_period_s`` inside a contact,
adds a corrective contact at the end when the slider is off the goal (and plans again after
those if a replanner is given), and otherwise
fixes the pusher command ramp the :class:`~contactplan.sim.closed_loop.PlanFollower` chooses.
"""

from __future__ import annotations

import logging
import time
from collections import Counter

import numpy as np

from contactplan.errors import ContactPlanError
from contactplan.pushing.sequence import SequenceConfig
from contactplan.sim.correct import corrective_plan, off_goal
from contactplan.sim.mpc import MPCConfig
from contactplan.sim.open_loop import PlanMotion
from contactplan.sim.record import goal_errors
from contactplan.sim.scene import SimConfig

log = logging.getLogger(__name__)

MAX_DURATION_FACTOR = 3.0
"""A run stops at the latest this many times the first plan's duration (plus 10 s) after its
start, or after the start of its last correction or new plan, measured by that plan."""

CONTACT_STRETCH = 2.0
"""In-contact solves stop once a contact has lasted this many times what it had left when it
began (plus one solve period): a rest of the contact that each solve puts off again would
otherwise hold the contact until the run's time limit."""


class _Execution:
    """The plan in execution: document, motion, controller and the time its plan started;
    swapped when the rest of the plan is solved again or a new plan is made."""

    def __init__(self, document: dict, origin_s: float, mpc: MPCConfig, mu: float | None, follower_type) -> None:
        self.document, self.origin_s = document, origin_s
        self.motion = PlanMotion.from_document(document)
        self.follower = follower_type(document, self.motion, mpc, mu)
        self.resolved_after: set[int] = set()
        self.last_solve_s = 0.0
        self.rank = _contact_ranks(document, self.motion, self.follower.phases)

    def _next_rank(self, index: int) -> int:
        """The rank among the plan's contact segments of the first contact phase from ``index`` on."""
        return next(self.rank[j] for j in range(index, len(self.rank)) if self.rank[j] is not None)

    def contacts_done(self, t: float) -> int | None:
        """How many contact phases lie behind, when ``t`` falls in a free phase that follows a
        contact and precedes another; else None."""
        f = self.follower
        index = f._phase(t - self.origin_s - f.delay_s)
        cut = f.phases
        if cut[index].face is not None or index == 0 or cut[index - 1].face is None:
            return None
        if not any(p.face is not None for p in cut[index + 1 :]):
            return None
        return self._next_rank(index)

    def contact_left_s(self, t: float) -> float | None:
        """Plan time left in the contact phase that ``t`` falls in (None: not in contact)."""
        f = self.follower
        t_plan = t - self.origin_s - f.delay_s
        phase = f.phases[f._phase(t_plan)]
        return None if phase.face is None or t_plan < 0 else phase.t_end_s - t_plan

    def in_contact(self, t: float, mpc: MPCConfig) -> tuple[int, float] | None:
        """(index of the contact, fraction of it done) when ``t`` falls in a contact phase at
        least ``mpc.resolve_period_s`` after its start or the last solve, with at least that
        much of it left; else None."""
        f = self.follower
        t_plan = t - self.origin_s - f.delay_s
        index = f._phase(t_plan)
        phase = f.phases[index]
        if phase.face is None or t_plan < 0 or t_plan > phase.t_end_s - mpc.resolve_period_s:
            return None
        if t_plan - max(phase.t_start_s, self.last_solve_s) < mpc.resolve_period_s:
            return None
        return self.rank[index], (t_plan - phase.t_start_s) / (phase.t_end_s - phase.t_start_s)


def _contact_ranks(document: dict, motion: PlanMotion, phases) -> list[int | None]:
    """Per phase, the rank of its contact among the plan's contact segments (None: free).

    Phases follow the forces and segments the mode names; a contact segment without force
    (a touch that moves nothing) has no phase, so the two counts differ after one."""
    from contactplan.pushing.sequence import segments

    rank_of_knot: dict[int, int] = {}
    for rank, seg in enumerate(s for s in segments(document) if s.face is not None):
        rank_of_knot.update({k: rank for k in seg.knots})
    ranks: list[int | None] = []
    for phase in phases:
        if phase.face is None:
            ranks.append(None)
            continue
        first = (k for k in range(len(motion.t) - 1) if motion.contact[k] and motion.t[k] <= phase.t_start_s + 1e-9 < motion.t[k + 1])
        k = next(first, None)
        previous = max((r for r in ranks if r is not None), default=-1)
        ranks.append(rank_of_knot.get(k, previous + 1) if k is not None else previous + 1)
    return ranks


def _resolve(execution: _Execution, pose, pusher, config: SimConfig, done: int, progress: float | None = None):
    """The rest of the plan solved again from the measured state (:func:`resolve_sequence`)."""
    from contactplan.pushing.sequence import SequenceConfig, SequenceStatus, resolve_sequence

    execution.resolved_after.add(done)
    execution.last_solve_s = float("inf")
    solution = resolve_sequence(execution.document, config.reference or SequenceConfig(), pose, pusher, first_contact=done, progress=progress)
    if solution.status is not SequenceStatus.SOLVED:
        log.info("closed loop: solving the rest of the plan again after contact %d failed (%s)", done, solution.solver_status)
    return solution


class ClosedLoopRun:
    """One closed-loop execution (see module docstring); ``run()`` then ``metrics()``."""

    def __init__(self, scene, simulator, root, recorder, reference: dict, config: SimConfig, mpc: MPCConfig, replan, follower_type) -> None:
        self.scene, self.simulator, self.root, self.recorder = scene, simulator, root, recorder
        self.config, self.mpc, self.replan, self.follower_type = config, mpc, replan, follower_type
        self.execution = self._new(reference, config.hold_s)
        self.pending = None
        self.contact_clock: tuple[float, float] | None = None  # (start of the contact in run time, its allowance), s
        self.t = 0.0
        self.limit_s = config.hold_s + MAX_DURATION_FACTOR * self.execution.motion.t[-1] + 10.0
        self.stats = {"families": Counter(), "delays": 0.0, "replan_times": [], "replan_costs": [], "resolve_times": [], "resolve_failures": 0, "corrections": [], "plan_end": None}

    def _new(self, document: dict, origin_s: float) -> _Execution:
        return _Execution(document, origin_s, self.mpc, self.config.friction_pusher, self.follower_type)

    def _follow(self, document: dict) -> None:
        """A new plan (a correction or a replan) from now on; the run's time limit grows by its share."""
        self._swap(self._new(document, self.t))
        self.limit_s = max(self.limit_s, self.t + MAX_DURATION_FACTOR * self.execution.motion.t[-1] + 10.0)

    def _swap(self, new: _Execution) -> None:
        self.stats["families"] += self.execution.follower.families
        self.stats["delays"] += self.execution.follower.delay_s
        self.execution = new
        self.recorder.motion = new.motion

    def _end_or_replan(self) -> bool:
        """At the end of the plan: True to stop; else a corrective contact or a new plan has
        been swapped in."""
        pose, mpc = self.recorder.pose(), self.mpc
        if self.stats["plan_end"] is None:
            self.stats["plan_end"] = goal_errors(pose, self.execution.motion.goal)
        if not off_goal(pose, self.execution.motion.goal, mpc.goal_position_m, mpc.goal_angle_rad):
            return True
        if len(self.stats["corrections"]) < mpc.max_corrections:
            started = time.perf_counter()
            document = corrective_plan(self.execution.document, pose, self.recorder.pusher_position(), self.config.reference or SequenceConfig())
            self.stats["corrections"].append(time.perf_counter() - started)
            if document is not None:
                self._follow(document)
                log.info("closed loop: corrective contact %d, %.1f s", len(self.stats["corrections"]), self.execution.motion.t[-1])
                return False
        if self.replan is None or len(self.stats["replan_times"]) >= mpc.max_replans:
            return True
        try:
            document = self.replan(pose, self.recorder.pusher_position())
        except ContactPlanError as exc:
            log.warning("closed loop: planning again from the measured pose failed: %s", exc)
            return True
        self.stats["replan_times"].append(self.t)
        self.stats["replan_costs"].append(float(document["cost"]))
        self._follow(document)
        log.info("closed loop: plan %d from the measured pose, %.1f s", len(self.stats["replan_times"]), self.execution.motion.t[-1])
        return False

    def _maybe_resolve(self) -> None:
        if self.pending is not None:
            return
        e, mpc = self.execution, self.mpc
        done = e.contacts_done(self.t) if mpc.resolve_contacts else None
        # Inside a contact only while the pusher is on its face: off it, the follower brings
        # it back first, and a solve would pin the contact point where the pusher is not.
        on_face = e.follower.on_face(self.recorder.pose(), self.recorder.pusher_position())
        left = e.contact_left_s(self.t)
        if left is None:
            self.contact_clock = None
        elif self.contact_clock is None:
            self.contact_clock = (self.t, CONTACT_STRETCH * left + mpc.resolve_period_s)
        in_time = self.contact_clock is not None and self.t - self.contact_clock[0] <= self.contact_clock[1]
        inside = e.in_contact(self.t, mpc) if mpc.resolve_in_contact and on_face and in_time else None
        if inside is None and (done is None or done in e.resolved_after):
            return
        done, progress = inside if inside is not None else (done, None)
        solution = _resolve(e, self.recorder.pose(), self.recorder.pusher_position(), self.config, done, progress)
        self.stats["resolve_times"].append(solution.solve_time_s)
        if solution.document is None:
            self.stats["resolve_failures"] += 1
        else:
            self.pending = (solution.document, self.t + mpc.solve_latency_s, self.t)

    def _control(self) -> None:
        """One control period: the follower's command as a ramp, the simulation advanced, samples recorded."""
        e, period = self.execution, self.mpc.control_period_s
        f = e.follower
        desired = f.desired_state(self.t - e.origin_s, self.recorder.pose(), self.recorder.pusher_position(), period)
        start = desired[:2] - desired[2:] * period
        self.scene.ramp.FixValue(self.root, np.array([start[0], start[1], desired[2], desired[3], self.t]))
        samples = max(1, int(round(period / self.config.sample_period_s)))
        for j in range(1, samples + 1):
            now = self.t + period * j / samples
            self.simulator.AdvanceTo(now)
            self.recorder.sample(now, now - e.origin_s - f.delay_s, start + desired[2:] * (now - self.t))
        self.t += period

    def run(self) -> None:
        self.recorder.sample(0.0, -self.config.hold_s, self.execution.motion.p[0])
        while self.t < self.limit_s:
            e = self.execution
            if self.pending is not None and self.t >= self.pending[1] - 1e-9:
                self._swap(self._new(self.pending[0], self.pending[2]))
                self.pending = None
                continue
            if self.t >= e.origin_s + e.motion.t[-1] + e.follower.delay_s + self.config.settle_s - 1e-9:
                if self._end_or_replan():
                    return
                continue
            self._maybe_resolve()
            self._control()
        log.warning("closed loop: stopped at the time limit, %.1f s", self.limit_s)

    def metrics(self) -> dict:
        s = self.stats
        return {
            "mpc_families": dict(s["families"] + self.execution.follower.families),
            "contact_extension_s": s["delays"] + self.execution.follower.delay_s,
            "resolves": len(s["resolve_times"]) - s["resolve_failures"],
            "resolve_failures": s["resolve_failures"],
            "resolve_times_s": s["resolve_times"],
            "plan_end_position_error_m": None if s["plan_end"] is None else s["plan_end"][0],
            "plan_end_angle_error_rad": None if s["plan_end"] is None else s["plan_end"][1],
            "corrections": len(s["corrections"]),
            "correction_solve_times_s": s["corrections"],
            "replans": len(s["replan_times"]),
            "replan_times_s": s["replan_times"],
            "replan_costs": s["replan_costs"],
        }
