"""What a mode-free planning problem *is*: bodies, fingers, contact pairs, costs, targets.

Everything here declares facts in SI units (metres, kilograms, seconds, radians); the
encoders in :mod:`~contactplan.implicit.complementarity` and
:mod:`~contactplan.implicit.transcription` turn them into a QCQP. World frame W: x to the
right along the table surface, y up, the table is the half-plane y ≤ 0. Body frame B of a
box: origin at its centre, axes along its edges; its pose is (x, y, θ) with R(θ) = R_WB.

Conventions shared by every module:

* A **face** of a box ("left", "right", "bottom", "top") has outward normal n_B and
  tangent t_B = (n_y, −n_x) (the normal turned clockwise by 90°).
* A **finger contact** pushes the box along −n_B with normal force λ_n ≥ 0 and friction
  λ_t along t_B; a **table contact** at a body point r_B pushes the box along +y (world)
  with λ_n and friction λ_t along +x.
* The relative velocity v_rel of a contact is the velocity of the box point relative to the
  other side, along the contact tangent (table: +x; finger: t_B). "sliding right" means
  v_rel > 0, "sliding left" v_rel < 0.

Validation happens here, before any program is built: every error is an
:class:`~contactplan.errors.InputError` naming the task, the field and the value.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from typing import Literal

from contactplan.implicit.link import LinkFinger
from contactplan.implicit.validation import choice as _choice
from contactplan.implicit.validation import fail as _fail
from contactplan.implicit.validation import finite as _finite
from contactplan.implicit.validation import non_negative as _non_negative
from contactplan.implicit.validation import positive as _positive
from contactplan.implicit.validation import vector as _vector

Motion = Literal["planar", "translate", "slide_x"]
FaceName = Literal["left", "right", "bottom", "top"]

FACE_NORMALS: dict[str, tuple[float, float]] = {
    "left": (-1.0, 0.0),
    "right": (1.0, 0.0),
    "bottom": (0.0, -1.0),
    "top": (0.0, 1.0),
}
"""Outward unit normal n_B of each face of a box, in the body frame."""

NAMED_POINTS: dict[str, tuple[float, float]] = {
    "bottom_left": (-0.5, -0.5),
    "bottom_right": (0.5, -0.5),
    "top_left": (-0.5, 0.5),
    "top_right": (0.5, 0.5),
    "bottom": (0.0, -0.5),
    "top": (0.0, 0.5),
    "left": (-0.5, 0.0),
    "right": (0.5, 0.0),
}
"""Named boundary points of a box as fractions (of width, of height) in the body frame."""

CORNERS = ("bottom_left", "bottom_right", "top_right", "top_left")

STANDARD_GRAVITY = 9.81


@dataclass(frozen=True)
class Box:
    """A rigid rectangular box moving in the vertical plane.

    Attributes:
        name: unique name of the body.
        width: extent along the body x axis, m.
        height: extent along the body y axis, m.
        mass: kg; its weight m·g acts at the centre.
        pose: initial (x, y, θ) of the centre in W, m and rad.
        motion: ``"planar"`` (x, y, θ free), ``"translate"`` (x, y free, θ held at its
            initial value, force and torque balance enforced: the planar problem restricted
            to plans that do not turn the box) or ``"slide_x"`` (only x free: y and θ are
            held at their initial values, force balance is still enforced along x and y,
            the torque is taken by the guide).
        heading_range: optional (θ_min, θ_max), rad: a constraint of the task, the box's
            heading stays inside it at every knot (e.g. "push without tipping"). It
            restricts the problem, so a lower bound certified with it holds for the plans
            that respect it; ``None`` (default) leaves the heading free.
    """

    name: str
    width: float
    height: float
    mass: float
    pose: tuple[float, float, float]
    motion: Motion = "planar"
    heading_range: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        owner = f"Box {self.name!r}"
        if not isinstance(self.name, str) or not self.name:
            raise _fail("Box", "name", self.name, "a non-empty string")
        object.__setattr__(self, "width", _positive(owner, "width", self.width))
        object.__setattr__(self, "height", _positive(owner, "height", self.height))
        object.__setattr__(self, "mass", _positive(owner, "mass", self.mass))
        object.__setattr__(self, "pose", _vector(owner, "pose", self.pose, 3))
        _choice(owner, "motion", self.motion, ("planar", "translate", "slide_x"))
        if self.heading_range is not None:
            lo, hi = _vector(owner, "heading_range", self.heading_range, 2)
            if not lo <= self.pose[2] <= hi:
                raise _fail(owner, "heading_range", self.heading_range,
                            f"(θ_min, θ_max) with θ_min ≤ θ_start = {self.pose[2]:g} ≤ θ_max")
            object.__setattr__(self, "heading_range", (lo, hi))

    def point(self, name_or_xy: str | tuple[float, float]) -> tuple[float, float]:
        """Body-frame coordinates r_B of a named boundary point or of explicit coordinates."""
        if isinstance(name_or_xy, str):
            fx, fy = NAMED_POINTS[name_or_xy]
            return (fx * self.width, fy * self.height)
        return (float(name_or_xy[0]), float(name_or_xy[1]))

    def corners(self) -> list[tuple[float, float]]:
        """Body-frame corners, counter-clockwise from the bottom left."""
        return [self.point(c) for c in CORNERS]

    def face_offset(self, face: str) -> float:
        """Distance d from the centre to ``face``: the face is n_Bᵀ r = d."""
        return 0.5 * (self.width if face in ("left", "right") else self.height)

    def face_half_length(self, face: str) -> float:
        """Half the length of ``face`` (its extent along t_B)."""
        return 0.5 * (self.height if face in ("left", "right") else self.width)


@dataclass(frozen=True)
class Finger:
    """A kinematic point finger; its motion is the input.

    Attributes:
        name: unique name.
        position: initial position in W, m.
        max_step: largest displacement per time step along each world axis, m.
        motion: ``"planar"`` or ``"slide_x"`` (y held at its initial value).
    """

    name: str
    position: tuple[float, float]
    max_step: float
    motion: Motion = "planar"

    def __post_init__(self) -> None:
        owner = f"Finger {self.name!r}"
        if not isinstance(self.name, str) or not self.name:
            raise _fail("Finger", "name", self.name, "a non-empty string")
        object.__setattr__(self, "position", _vector(owner, "position", self.position, 2))
        object.__setattr__(self, "max_step", _positive(owner, "max_step", self.max_step))
        _choice(owner, "motion", self.motion, ("planar", "slide_x"))


@dataclass(frozen=True)
class FingerContact:
    """Point finger ``finger`` against face ``face`` of box ``body``.

    The finger stays in the slab in front of the face: signed distance
    φ = n_Bᵀ p_BF − d ≥ 0 and |t_Bᵀ p_BF| ≤ half the face length (this is also its
    non-penetration constraint with the box).

    Attributes:
        friction: Coulomb coefficient μ ≥ 0 (0: frictionless, no friction variables).
    """

    finger: str
    body: str
    face: FaceName
    friction: float

    def __post_init__(self) -> None:
        owner = f"FingerContact {self.finger!r}/{self.body!r}"
        _choice(owner, "face", self.face, tuple(FACE_NORMALS))
        object.__setattr__(self, "friction", _non_negative(owner, "friction", self.friction))

    @property
    def name(self) -> str:
        return f"{self.finger}/{self.body}:{self.face}"


@dataclass(frozen=True)
class TableContact:
    """A boundary point of box ``body`` against the table (signed distance = its height).

    Attributes:
        point: a name from :data:`NAMED_POINTS` or body-frame coordinates (m).
        friction: Coulomb coefficient μ ≥ 0.
        no_slip: if true the point must not slide, v_rel = 0 at every step (a pivot).
    """

    body: str
    point: str | tuple[float, float]
    friction: float
    no_slip: bool = False

    def __post_init__(self) -> None:
        owner = f"TableContact {self.body!r}"
        if isinstance(self.point, str):
            _choice(owner, "point", self.point, tuple(NAMED_POINTS))
        else:
            object.__setattr__(self, "point", _vector(owner, "point", self.point, 2))
        object.__setattr__(self, "friction", _non_negative(owner, "friction", self.friction))
        if not isinstance(self.no_slip, bool):
            raise _fail(owner, "no_slip", self.no_slip, "true or false")

    @property
    def name(self) -> str:
        label = self.point if isinstance(self.point, str) else f"{self.point[0]:g},{self.point[1]:g}"
        return f"{self.body}:{label}/table"


@dataclass(frozen=True)
class Costs:
    """Weights of the quadratic cost, applied to non-dimensional quantities.

    Lengths are divided by the task's length scale L, forces by its force scale m·g, one
    time step is the unit of time. Per step k ≥ 1 the cost is

        w_f Σ_fingers ‖Δp_WF‖² + w_b Σ_bodies (‖Δp_WB‖² + ‖Δ(c, s)‖²)
        + w_λ Σ_contacts (λ_n² + λ_f⁺² + λ_f⁻²) + w_γ Σ_contacts γ²,

    and the force terms also count at k = 0.
    """

    finger_motion: float = 1.0
    body_motion: float = 1.0
    force: float = 0.01
    slack: float = 0.001

    def __post_init__(self) -> None:
        for f in fields(self):
            object.__setattr__(self, f.name, _non_negative("Costs", f.name, getattr(self, f.name)))


@dataclass(frozen=True)
class BodyTarget:
    """Final pose constraints of a body; ``None`` leaves a coordinate free."""

    body: str
    x: float | None = None
    y: float | None = None
    theta: float | None = None

    def __post_init__(self) -> None:
        owner = f"BodyTarget {self.body!r}"
        for name in ("x", "y", "theta"):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, _finite(owner, name, value))


@dataclass(frozen=True)
class FingerTarget:
    """Final position constraints of a finger; ``None`` leaves a coordinate free."""

    finger: str
    x: float | None = None
    y: float | None = None

    def __post_init__(self) -> None:
        owner = f"FingerTarget {self.finger!r}"
        for name in ("x", "y"):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, _finite(owner, name, value))


@dataclass(frozen=True)
class Task:
    """A whole mode-free planning problem.

    Attributes:
        name: task name (used in file names and messages).
        bodies, fingers: the movable things.
        contacts: finger/face and point/table contact pairs; every contact gets the
            complementarity constraints of :mod:`~contactplan.implicit.complementarity`.
        body_targets, finger_targets: final-state constraints.
        horizon: number of knot points N (k = 0 … N−1); knot 0 is the given start.
        time_step: Δt between knots, s (backward Euler).
        workspace: (x_min, x_max, y_max) bounding the body centres and fingers, m
            (the table y = 0 bounds them below).
        max_body_step: largest displacement of a body centre per step along each axis, m.
        max_rotation_step: largest rotation of a body per step, rad.
        max_force: upper bound of every force component, in multiples of the heaviest
            weight m·g.
        gravity: g, m/s².
        costs: weights of the cost.
        description: one line for humans.
    """

    name: str
    bodies: tuple[Box, ...]
    fingers: tuple[Finger | LinkFinger, ...]
    contacts: tuple[FingerContact | TableContact, ...]
    body_targets: tuple[BodyTarget, ...] = ()
    finger_targets: tuple[FingerTarget, ...] = ()
    horizon: int = 10
    time_step: float = 0.1
    workspace: tuple[float, float, float] = (-1.0, 1.0, 1.0)
    max_body_step: float = 0.1
    max_rotation_step: float = 0.4
    max_force: float = 4.0
    gravity: float = STANDARD_GRAVITY
    costs: Costs = field(default_factory=Costs)
    description: str = ""

    def __post_init__(self) -> None:
        owner = f"Task {self.name!r}"
        for name in ("bodies", "fingers", "contacts", "body_targets", "finger_targets"):
            object.__setattr__(self, name, tuple(getattr(self, name)))
        if not self.bodies:
            raise _fail(owner, "bodies", self.bodies, "a non-empty list of boxes")
        if not self.contacts:
            raise _fail(owner, "contacts", self.contacts, "a non-empty list of contact pairs")
        if isinstance(self.horizon, bool) or not isinstance(self.horizon, int) or self.horizon < 2:
            raise _fail(owner, "horizon", self.horizon, "an integer ≥ 2")
        for name in ("time_step", "max_body_step", "max_rotation_step", "max_force", "gravity"):
            object.__setattr__(self, name, _positive(owner, name, getattr(self, name)))
        object.__setattr__(self, "workspace", _vector(owner, "workspace", self.workspace, 3))
        x_min, x_max, y_max = self.workspace
        if not (x_min < x_max and y_max > 0.0):
            raise _fail(owner, "workspace", self.workspace, "(x_min, x_max, y_max) with x_min < x_max and y_max > 0")
        self._validate_names(owner)
        self._validate_contacts(owner)
        self._validate_start(owner)
        self._validate_targets(owner)

    def _validate_names(self, owner: str) -> None:
        for kind, items in (("bodies", self.bodies), ("fingers", self.fingers)):
            names = [item.name for item in items]
            duplicates = sorted({n for n in names if names.count(n) > 1})
            if duplicates:
                raise _fail(owner, kind, duplicates, "uniquely named (duplicates found)")
        clash = {b.name for b in self.bodies} & {f.name for f in self.fingers}
        if clash:
            raise _fail(owner, "fingers", sorted(clash), "named differently from every body")
        contact_names = [c.name for c in self.contacts]
        duplicates = sorted({n for n in contact_names if contact_names.count(n) > 1})
        if duplicates:
            raise _fail(owner, "contacts", duplicates, "distinct contact pairs (duplicates found)")

    def _validate_contacts(self, owner: str) -> None:
        bodies = {b.name: b for b in self.bodies}
        fingers = {f.name for f in self.fingers}
        faces_of: dict[tuple[str, str], str] = {}
        for contact in self.contacts:
            if contact.body not in bodies:
                raise _fail(owner, f"contacts[{contact.name}].body", contact.body, "one of " + ", ".join(bodies))
            body = bodies[contact.body]
            if isinstance(contact, FingerContact):
                if contact.finger not in fingers:
                    raise _fail(owner, f"contacts[{contact.name}].finger", contact.finger,
                                "one of " + ", ".join(sorted(fingers)) if fingers else "a declared finger")
                key = (contact.finger, contact.body)
                if key in faces_of:
                    raise _fail(owner, f"contacts[{contact.name}].face", contact.face,
                                f"the only face of {contact.body!r} touched by {contact.finger!r} "
                                f"(it already touches face {faces_of[key]!r})")
                faces_of[key] = contact.face
            elif isinstance(contact, TableContact):
                rx, ry = body.point(contact.point)
                hw, hh = 0.5 * body.width, 0.5 * body.height
                inside = abs(rx) <= hw * (1 + 1e-9) and abs(ry) <= hh * (1 + 1e-9)
                on_edge = math.isclose(abs(rx), hw, rel_tol=1e-9) or math.isclose(abs(ry), hh, rel_tol=1e-9)
                if not (inside and on_edge):
                    raise _fail(owner, f"contacts[{contact.name}].point", contact.point,
                                f"a point on the boundary of {body.name!r} (|x| ≤ {hw:g}, |y| ≤ {hh:g}, on an edge)")
            else:
                raise _fail(owner, "contacts", contact, "FingerContact or TableContact entries")

    def _validate_start(self, owner: str) -> None:
        x_min, x_max, y_max = self.workspace
        tol = 1e-9 * self.length_scale
        for body in self.bodies:
            x, y, theta = body.pose
            if not (x_min <= x <= x_max and 0.0 <= y <= y_max):
                raise _fail(owner, f"bodies[{body.name}].pose", body.pose, f"inside the workspace {self.workspace}")
            for cx, cy in body.corners():
                height = y + math.sin(theta) * cx + math.cos(theta) * cy
                if height < -tol:
                    raise _fail(owner, f"bodies[{body.name}].pose", body.pose,
                                "a pose with every corner on or above the table (y ≥ 0)")
        bodies = {b.name: b for b in self.bodies}
        for finger in self.fingers:
            fx, fy = finger.position
            if not (x_min <= fx <= x_max and 0.0 <= fy <= y_max):
                raise _fail(owner, f"fingers[{finger.name}].position", finger.position,
                            f"inside the workspace {self.workspace} and above the table")
        for contact in self.contacts:
            if isinstance(contact, FingerContact):
                finger = next(f for f in self.fingers if f.name == contact.finger)
                body = bodies[contact.body]
                normal, tangent = finger_slab_coordinates(body, body.pose, contact.face, finger.position)
                if normal < -tol or abs(tangent) > body.face_half_length(contact.face) + tol:
                    raise _fail(owner, f"fingers[{finger.name}].position", finger.position,
                                f"in front of face {contact.face!r} of {body.name!r} (outside the box, "
                                f"within the face's extent); its distance is {normal:.4g} m and "
                                f"its offset along the face {tangent:.4g} m")

    def _validate_targets(self, owner: str) -> None:
        bodies = {b.name: b for b in self.bodies}
        fingers = {f.name: f for f in self.fingers}
        x_min, x_max, y_max = self.workspace
        steps = self.horizon - 1
        for target in self.body_targets:
            if target.body not in bodies:
                raise _fail(owner, "body_targets.body", target.body, "one of " + ", ".join(bodies))
            body = bodies[target.body]
            x0, y0, theta0 = body.pose
            if target.x is not None and not x_min <= target.x <= x_max:
                raise _fail(owner, f"body_targets[{body.name}].x", target.x, f"inside the workspace [{x_min}, {x_max}]")
            if target.y is not None and not 0.0 <= target.y <= y_max:
                raise _fail(owner, f"body_targets[{body.name}].y", target.y, f"inside the workspace [0, {y_max}]")
            if body.motion != "planar":
                for name, start in ((("y", y0),) if body.motion == "slide_x" else ()) + (("theta", theta0),):
                    value = getattr(target, name)
                    if value is not None and not math.isclose(value, start, abs_tol=1e-12):
                        raise _fail(owner, f"body_targets[{body.name}].{name}", value,
                                    f"its start value {start} (the body's motion is {body.motion!r})")
            if target.theta is not None and body.heading_range is not None and not (
                    body.heading_range[0] <= target.theta <= body.heading_range[1]):
                raise _fail(owner, f"body_targets[{body.name}].theta", target.theta,
                            f"inside the box's heading_range {body.heading_range}")
            if target.theta is not None and target.y is not None:
                lowest = min(target.y + math.sin(target.theta) * cx + math.cos(target.theta) * cy
                             for cx, cy in body.corners())
                if lowest < -1e-9 * self.length_scale:
                    raise _fail(owner, f"body_targets[{body.name}]", (target.x, target.y, target.theta),
                                f"a pose above the table (its lowest corner would be at y = {lowest:.4g} m)")
            for name, start, limit, unit in (("x", x0, self.max_body_step, "m"), ("y", y0, self.max_body_step, "m"),
                                             ("theta", theta0, self.max_rotation_step, "rad")):
                value = getattr(target, name)
                if value is not None and abs(value - start) > steps * limit * (1 + 1e-9):
                    raise _fail(owner, f"body_targets[{body.name}].{name}", value,
                                f"reachable in {steps} steps of at most {limit:g} {unit} from {start:g} "
                                f"(increase horizon or the step limit)")
        for target in self.finger_targets:
            if target.finger not in fingers:
                raise _fail(owner, "finger_targets.finger", target.finger, "one of " + ", ".join(fingers))
            finger = fingers[target.finger]
            for index, name in enumerate(("x", "y")):
                value = getattr(target, name)
                if value is None:
                    continue
                start = finger.position[index]
                low, high = (x_min, x_max) if name == "x" else (0.0, y_max)
                if not low <= value <= high:
                    raise _fail(owner, f"finger_targets[{finger.name}].{name}", value, f"inside [{low}, {high}]")
                if name == "y" and finger.motion == "slide_x" and not math.isclose(value, start, abs_tol=1e-12):
                    raise _fail(owner, f"finger_targets[{finger.name}].y", value,
                                f"its start value {start} (the finger only slides along x)")
                if abs(value - start) > steps * finger.max_step * (1 + 1e-9):
                    raise _fail(owner, f"finger_targets[{finger.name}].{name}", value,
                                f"reachable in {steps} steps of at most {finger.max_step:g} m from {start:g} "
                                f"(increase horizon or max_step)")

    @property
    def length_scale(self) -> float:
        """L: the largest box dimension, m."""
        return max(max(b.width, b.height) for b in self.bodies)

    @property
    def force_scale(self) -> float:
        """F: the heaviest weight m·g, N."""
        return max(b.mass for b in self.bodies) * self.gravity

    def body(self, name: str) -> Box:
        return next(b for b in self.bodies if b.name == name)

    def finger(self, name: str) -> Finger | LinkFinger:
        return next(f for f in self.fingers if f.name == name)

    def with_horizon(self, horizon: int) -> "Task":
        """The same task with another number of knot points (re-validated)."""
        return replace(self, horizon=horizon)


def finger_slab_coordinates(
    body: Box, pose: tuple[float, float, float], face: str, finger_W: tuple[float, float]
) -> tuple[float, float]:
    """(φ, t) of a finger w.r.t. a face: φ = n_Bᵀ p_BF − d, t = t_Bᵀ p_BF, p_BF = R_WBᵀ(p_WF − p_WB)."""
    x, y, theta = pose
    c, s = math.cos(theta), math.sin(theta)
    dx, dy = finger_W[0] - x, finger_W[1] - y
    bx, by = c * dx + s * dy, -s * dx + c * dy
    nx, ny = FACE_NORMALS[face]
    return nx * bx + ny * by - body.face_offset(face), ny * bx - nx * by
