"""A Drake scene for replaying a pushing plan: table, slider and a position-controlled pusher.

* Table: a rigid hydroelastic half-space z ≤ 0 in W.
* Slider S: the plan's polygon extruded to ``slider_height_m``, mass from the plan,
  inertia of a uniform prism. Its support should give the uniform pressure over the
  footprint that the planner's limit surface assumes (τ_max from it):
  - parts that are all rectangles (box, sugar box, T): one compliant hydroelastic Box
    per part on the rigid table. Hand-built plans that follow the limit-surface model
    exactly are reproduced to 0.2 mm for a centred push and within 3–4° over 95° of
    rotation off centre (tests/test_sim.py).
  - other convex parts: Drake's compliant convex meshes (tetrahedra from the centroid)
    gave a pressure field that turned a centred push by 10°, so the footprint instead
    rests on a square grid of small spheres (point contact, ``support_spacing_m``),
    equal loads by construction, and the convex prisms, lifted clear of the table,
    only meet the pusher.
* Pusher P: a vertical cylinder of the plan's radius on two prismatic joints (x, y),
  driven by Drake's implicit PD actuators towards a desired state [p_WP; v_WP]. It
  clears the table by ``pusher_clearance_m`` and touches the slider by point contact.

Friction: Drake combines the coefficients of two geometries as μ = 2 μ₁μ₂ / (μ₁ + μ₂),
so the geometry coefficients are chosen (:func:`geometry_friction`) to give the plan's
slider–table and pusher–slider coefficients for those two pairs.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from contactplan.errors import InputError


@dataclass(frozen=True)
class SimConfig:
    """Parameters of the simulation (SI units in the names).

    Attributes:
        time_step_s: period of the discrete MultibodyPlant (SAP contact solver).
        slider_height_m: extrusion height of the slider polygon.
        hydroelastic_modulus_pa: hydroelastic modulus of the compliant slider.
        hunt_crossley_dissipation_s_per_m: Hunt–Crossley dissipation of the slider.
        pusher_mass_kg: mass of the pusher (and, again, of its x carriage).
        pusher_stiffness_n_per_m: PD stiffness of each pusher joint.
        pusher_damping_ns_per_m: PD damping of each pusher joint.
        pusher_clearance_m: gap between the pusher's lower end and the table.
        hold_s: time the pusher waits at its start while the slider settles.
        settle_s: time simulated after the plan ends.
        command_rate_hz: samples per second of the pusher command (plus every knot).
        sample_period_s: period of the recorded trajectory.
        start_offset: displacement (dx m, dy m, dθ rad) of the simulated slider's initial
            pose from the plan's start, to test how execution copes with a misplaced slider.
        friction_pusher: pusher–slider friction coefficient of the simulated world;
            None (default) takes the plan's. A plan made with a smaller coefficient than
            the world's keeps its forces inside the world's friction cone.
    """

    time_step_s: float = 1e-3
    slider_height_m: float = 0.05
    hydroelastic_modulus_pa: float = 1e6
    hunt_crossley_dissipation_s_per_m: float = 10.0
    pusher_mass_kg: float = 0.5
    pusher_stiffness_n_per_m: float = 2000.0
    pusher_damping_ns_per_m: float = 100.0
    pusher_clearance_m: float = 0.005
    support_spacing_m: float = 0.02
    support_radius_m: float = 0.002
    hold_s: float = 0.3
    settle_s: float = 0.5
    command_rate_hz: float = 50.0
    sample_period_s: float = 0.02
    start_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    friction_pusher: float | None = None

    def __post_init__(self) -> None:
        for name, value in asdict(self).items():
            if name == "friction_pusher" and value is None:
                continue
            if name == "start_offset":
                if len(value) != 3 or not np.all(np.isfinite(np.asarray(value, dtype=float))):
                    raise InputError(f"SimConfig.start_offset must be three finite numbers (dx, dy, dθ); got {value!r}.")
                continue
            if not (isinstance(value, (int, float)) and np.isfinite(value) and value >= 0):
                raise InputError(f"SimConfig.{name} must be a non-negative finite number; got {value!r}.")
            zero_ok = name in ("hold_s", "settle_s", "pusher_clearance_m", "hunt_crossley_dissipation_s_per_m")
            if value == 0 and not zero_ok:
                raise InputError(f"SimConfig.{name} must be positive; got {value!r}.")
        if self.sample_period_s < self.time_step_s:
            raise InputError(
                f"SimConfig.sample_period_s ({self.sample_period_s}) must not be shorter than time_step_s ({self.time_step_s})."
            )


def geometry_friction(mu_table: float, mu_pusher: float) -> dict[str, float]:
    """Per-geometry coefficients whose pairwise combinations are the requested ones.

    With μ_slider = max(1, μ_table, μ_pusher), a geometry with x = μ μ_s / (2 μ_s − μ)
    gives 2 μ_s x / (μ_s + x) = μ for the pair (slider, geometry).
    """
    for name, mu in (("table", mu_table), ("pusher", mu_pusher)):
        if not (np.isfinite(mu) and mu > 0):
            raise InputError(f"friction coefficient {name} must be positive; got {mu!r}.")
    mu_s = max(1.0, mu_table, mu_pusher)
    return {
        "slider": mu_s,
        "table": mu_table * mu_s / (2 * mu_s - mu_table),
        "pusher": mu_pusher * mu_s / (2 * mu_s - mu_pusher),
    }


def rectangle(part: np.ndarray, tol: float = 1e-9) -> tuple[np.ndarray, tuple[float, float], float] | None:
    """(centre, (length, width), angle of the first edge) if ``part`` is a rectangle, else None."""
    if len(part) != 4:
        return None
    edges = np.roll(part, -1, axis=0) - part
    lengths = np.linalg.norm(edges, axis=1)
    unit = edges / lengths[:, None]
    right_angles = all(abs(float(unit[i] @ unit[(i + 1) % 4])) < tol for i in range(4))
    if not right_angles:
        return None
    return part.mean(axis=0), (float(lengths[0]), float(lengths[1])), float(np.arctan2(edges[0, 1], edges[0, 0]))


def support_points(parts, spacing: float) -> np.ndarray:
    """Points of a square grid of pitch ``spacing`` inside the union of ``parts`` (slider
    frame), centred on the footprint; at least the parts' centroids."""
    from shapely.geometry import Point, Polygon
    from shapely.ops import unary_union

    footprint = unary_union([Polygon(np.asarray(p, dtype=float)) for p in parts])
    x0, y0, x1, y1 = footprint.bounds
    xs = np.arange(x0 + 0.5 * ((x1 - x0) % spacing), x1 + 1e-12, spacing)
    ys = np.arange(y0 + 0.5 * ((y1 - y0) % spacing), y1 + 1e-12, spacing)
    inside = [(x, y) for x in xs for y in ys if footprint.buffer(-1e-9).contains(Point(x, y))]
    if len(inside) < 3:
        inside = [tuple(np.asarray(p, dtype=float).mean(axis=0)) for p in parts]
    return np.array(inside)


def planar_second_moments(outline: np.ndarray) -> tuple[float, float, float]:
    """Area A and second moments ∫y² dA, ∫x² dA of a simple CCW polygon about its frame origin."""
    v = np.asarray(outline, dtype=float)
    w = np.roll(v, -1, axis=0)
    cross = v[:, 0] * w[:, 1] - w[:, 0] * v[:, 1]
    area = 0.5 * float(np.sum(cross))
    i_x = float(np.sum(cross * (v[:, 1] ** 2 + v[:, 1] * w[:, 1] + w[:, 1] ** 2))) / 12.0
    i_y = float(np.sum(cross * (v[:, 0] ** 2 + v[:, 0] * w[:, 0] + w[:, 0] ** 2))) / 12.0
    return area, i_x, i_y


@dataclass
class Scene:
    """The built diagram and the handles the replay needs.

    ``command`` is the pusher's trajectory source, or None when a controller sets the
    plant's desired-state input itself (``desired_state``, [x, y, ẋ, ẏ] of the pusher).
    """

    diagram: object
    plant: object
    slider: object
    joints: tuple[object, object]
    command: object
    desired_state: object


def _proximity(mu: float, kind: str | None, config: SimConfig):
    from pydrake.geometry import (
        AddCompliantHydroelasticProperties,
        AddContactMaterial,
        AddRigidHydroelasticProperties,
        ProximityProperties,
    )
    from pydrake.multibody.plant import CoulombFriction

    props = ProximityProperties()
    AddContactMaterial(friction=CoulombFriction(mu, mu), properties=props)
    if kind == "compliant":
        AddCompliantHydroelasticProperties(
            resolution_hint=0.01, hydroelastic_modulus=config.hydroelastic_modulus_pa, properties=props
        )
        props.AddProperty("material", "hunt_crossley_dissipation", config.hunt_crossley_dissipation_s_per_m)
    elif kind == "rigid":
        AddRigidHydroelasticProperties(properties=props)
    return props


def build_scene(document: dict, config: SimConfig, command=None) -> Scene:
    """Build the scene for plan ``document``; ``command`` is the pusher's desired state,
    a pydrake trajectory of p_WP (m) whose value and first derivative drive the PD, or
    None to leave the desired-state input to a controller."""
    from pydrake.geometry import Box, Convex, Cylinder, HalfSpace, Sphere
    from pydrake.math import RigidTransform, RotationMatrix
    from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
    from pydrake.multibody.tree import PdControllerGains, PrismaticJoint, RotationalInertia, SpatialInertia
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import TrajectorySource

    mu_pusher = document["friction"]["pusher"] if config.friction_pusher is None else config.friction_pusher
    friction = geometry_friction(float(document["friction"]["table"]), float(mu_pusher))
    height = config.slider_height_m
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlant(
        MultibodyPlantConfig(
            time_step=config.time_step_s,
            contact_model="hydroelastic_with_fallback",
            discrete_contact_approximation="sap",
        ),
        builder,
    )
    plant.RegisterCollisionGeometry(plant.world_body(), RigidTransform(), HalfSpace(), "table", _proximity(friction["table"], "rigid", config))

    mass = float(document["mass"])
    area, i_x, i_y = planar_second_moments(np.asarray(document["slider"]["vertices"], dtype=float))
    density = mass / area
    inertia = RotationalInertia(
        density * i_x + mass * height**2 / 12, density * i_y + mass * height**2 / 12, density * (i_x + i_y)
    )
    slider = plant.AddRigidBody("slider", SpatialInertia.MakeFromCentralInertia(mass, np.zeros(3), inertia))
    parts = [np.asarray(part, dtype=float) for part in document["slider"]["parts"]]
    boxes = [rectangle(part) for part in parts]
    hydroelastic = all(box is not None for box in boxes)
    if hydroelastic:
        for k, (centre, size, angle) in enumerate(boxes):
            plant.RegisterCollisionGeometry(
                slider,
                RigidTransform(RotationMatrix.MakeZRotation(angle), [centre[0], centre[1], 0.0]),
                Box(size[0], size[1], height),
                f"slider_part_{k}",
                _proximity(friction["slider"], "compliant", config),
            )
    else:
        lift = 2 * config.support_radius_m
        for k, part in enumerate(parts):
            ring = np.ones((len(part), 1))
            points = np.vstack([np.hstack([part, (lift - 0.5 * height) * ring]), np.hstack([part, 0.5 * height * ring])]).T
            shape = Convex(np.asfortranarray(points), f"slider_part_{k}")
            plant.RegisterCollisionGeometry(slider, RigidTransform(), shape, f"slider_part_{k}", _proximity(friction["slider"], None, config))
        for k, point in enumerate(support_points(parts, config.support_spacing_m)):
            plant.RegisterCollisionGeometry(
                slider,
                RigidTransform([point[0], point[1], config.support_radius_m - 0.5 * height]),
                Sphere(config.support_radius_m),
                f"support_{k}",
                _proximity(friction["slider"], None, config),
            )

    radius = float(document["pusher_radius"])
    carriage = plant.AddRigidBody("pusher_carriage", SpatialInertia.SolidSphereWithMass(config.pusher_mass_kg, 0.01))
    pusher = plant.AddRigidBody(
        "pusher", SpatialInertia.SolidCylinderWithMass(config.pusher_mass_kg, radius, height, [0.0, 0.0, 1.0])
    )
    joint_x = plant.AddJoint(PrismaticJoint("pusher_x", plant.world_frame(), carriage.body_frame(), [1.0, 0.0, 0.0]))
    joint_y = plant.AddJoint(PrismaticJoint("pusher_y", carriage.body_frame(), pusher.body_frame(), [0.0, 1.0, 0.0]))
    plant.RegisterCollisionGeometry(
        pusher,
        RigidTransform([0.0, 0.0, 0.5 * height + config.pusher_clearance_m]),
        Cylinder(radius, height),
        "pusher",
        _proximity(friction["pusher"], None, config),
    )
    gains = PdControllerGains(p=config.pusher_stiffness_n_per_m, d=config.pusher_damping_ns_per_m)
    for joint in (joint_x, joint_y):
        plant.AddJointActuator(joint.name(), joint).set_controller_gains(gains)
    plant.Finalize()
    desired = plant.get_desired_state_input_port(pusher.model_instance())
    source = None
    if command is not None:
        source = builder.AddSystem(TrajectorySource(command, output_derivative_order=1))
        builder.Connect(source.get_output_port(), desired)
    return Scene(builder.Build(), plant, slider, (joint_x, joint_y), source, desired)
