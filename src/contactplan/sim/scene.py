"""A Drake scene for executing a pushing plan: table, slider and a robot that pushes it.

* Table: a rigid hydroelastic box whose top is z = 0 in W (the plan's frame), 1.2 m square.
* Slider S: the plan's polygon extruded to ``slider_height_m``, mass from the plan
  (or ``SimConfig.mass_kg``), inertia of a uniform prism. Its support should give the
  uniform pressure over the footprint that the planner's limit surface assumes (τ_max from it):
  - parts that are all rectangles (box, sugar box, T): one compliant hydroelastic Box
    per part on the rigid table. Hand-built plans that follow the limit-surface model
    exactly are reproduced to 0.2 mm for a centred push and within 3–4° over 95° of
    rotation off centre (tests/test_sim.py).
  - other convex parts: Drake's compliant convex meshes (tetrahedra from the centroid)
    gave a pressure field that turned a centred push by 10°, so the footprint instead
    rests on a square grid of small spheres (point contact, ``support_spacing_m``),
    equal loads by construction, and the convex prisms, lifted clear of the table,
    only meet the pusher.
* The robot (``SimConfig.robot``): ``"iiwa"``, a KUKA iiwa 7 with a finger of the plan's
  pusher radius under joint-level control (:mod:`contactplan.sim.arm`), or ``"finger"``, a
  cylinder of that radius on two PD-driven prismatic joints (:mod:`contactplan.sim.finger`).
  Either way the pusher's lower end clears the table by ``pusher_clearance_m`` and it touches
  the slider by point contact; it follows the desired pusher state of
  :class:`~contactplan.sim.command.PusherCommand`.

Friction: Drake combines the coefficients of two geometries as μ = 2 μ₁μ₂ / (μ₁ + μ₂),
so the geometry coefficients are chosen (:func:`geometry_friction`) to give the plan's
slider–table and pusher–slider coefficients (or the ``SimConfig`` overrides) for those pairs.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields

import numpy as np

from contactplan.errors import InputError
from contactplan.pushing.sequence import SequenceConfig
from contactplan.sim.iiwa import IiwaConfig

ROBOTS = ("iiwa", "finger")
TABLE_SIDE_M = 1.2
TABLE_THICKNESS_M = 0.1


@dataclass(frozen=True)
class SimConfig:
    """Parameters of the simulation (SI units in the names).

    Attributes:
        robot: ``"finger"`` (default here: an actuated cylinder, about three times faster to
            simulate, what batch users such as the dataset generator want) or ``"iiwa"``, the
            arm of the pushing paper's hardware (the default of ``contactplan simulate``).
        time_step_s: period of the discrete MultibodyPlant (SAP contact solver).
        slider_height_m: extrusion height of the slider polygon.
        hydroelastic_modulus_pa: hydroelastic modulus of the compliant slider.
        hunt_crossley_dissipation_s_per_m: Hunt–Crossley dissipation of the slider (and finger).
        finger_modulus_pa: hydroelastic modulus of a compliant finger (the pushing paper's
            code: 1e5); 0 (default): the finger meets the slider by point contact.
        relaxation_time_s: SAP's dissipation time scale of every contact. With Drake's default
            the finger–slider and slider–table contacts chatter (the finger's force jumps
            between zero and several times its mean, and the finger slides along faces with
            forces inside the friction cone); at 1 ms the force is steady
            (benchmarks/results/archive.md, simulation).
        point_contact_stiffness_n_per_m: stiffness of the point contacts (finger, and the point
            supports of non-rectangular sliders).
        pusher_mass_kg: mass of the finger robot's pusher (and, again, of its x carriage).
        pusher_stiffness_n_per_m: PD stiffness of each of the finger robot's joints.
        pusher_damping_ns_per_m: PD damping of each of the finger robot's joints.
        pusher_clearance_m: gap between the pusher's lower end and the table.
        support_spacing_m, support_radius_m: point supports of non-rectangular sliders.
        hold_s: time the pusher waits at its start while the slider settles.
        settle_s: time simulated after the plan ends (the success criterion is read then).
        command_rate_hz: samples per second of the open-loop pusher command (plus every knot).
        sample_period_s: period of the recorded trajectory.
        start_offset: displacement (dx m, dy m, dθ rad) of the simulated slider's initial
            pose from the plan's start, to test how execution copes with a misplaced slider.
        friction_pusher: pusher–slider friction coefficient of the simulated world; None
            (default) takes the plan's.
        friction_table: slider–table friction coefficient of the world; None: the plan's.
        mass_kg: slider mass of the world; None: the plan's.
        reference: how the plan's mode sequence is solved again, densely and inside a
            friction-cone margin, before it is executed (:mod:`contactplan.pushing.sequence`);
            None executes the plan's own knots.
        iiwa: placement and control of the arm (``robot="iiwa"``).
    """

    robot: str = "finger"
    time_step_s: float = 1e-3
    slider_height_m: float = 0.05
    hydroelastic_modulus_pa: float = 1e6
    hunt_crossley_dissipation_s_per_m: float = 10.0
    finger_modulus_pa: float = 0.0
    relaxation_time_s: float = 1e-3
    point_contact_stiffness_n_per_m: float = 2000.0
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
    friction_table: float | None = None
    mass_kg: float | None = None
    reference: SequenceConfig | None = field(default_factory=SequenceConfig)
    iiwa: IiwaConfig = field(default_factory=IiwaConfig)

    def __post_init__(self) -> None:
        if self.robot not in ROBOTS:
            raise InputError(f"SimConfig.robot must be one of {', '.join(ROBOTS)}; got {self.robot!r}.")
        offset = np.asarray(self.start_offset, dtype=float).ravel()
        if len(offset) != 3 or not np.all(np.isfinite(offset)):
            raise InputError(f"SimConfig.start_offset must be three finite numbers (dx, dy, dθ); got {self.start_offset!r}.")
        for item in fields(self):
            value = getattr(self, item.name)
            if item.name in ("robot", "start_offset", "reference", "iiwa"):
                continue
            optional = item.name in ("friction_pusher", "friction_table", "mass_kg")
            if optional and value is None:
                continue
            if not (isinstance(value, (int, float)) and np.isfinite(value) and value >= 0):
                raise InputError(f"SimConfig.{item.name} must be a non-negative finite number; got {value!r}.")
            zero_ok = item.name in ("hold_s", "settle_s", "pusher_clearance_m", "hunt_crossley_dissipation_s_per_m", "finger_modulus_pa")
            if value == 0 and not zero_ok:
                raise InputError(f"SimConfig.{item.name} must be positive; got {value!r}.")
        if self.sample_period_s < self.time_step_s:
            raise InputError(
                f"SimConfig.sample_period_s ({self.sample_period_s}) must not be shorter than time_step_s ({self.time_step_s})."
            )

    def world(self, document: dict) -> dict[str, float]:
        """The simulated world's mass (kg) and friction coefficients: the plan's unless overridden."""
        return {
            "mass_kg": float(document["mass"]) if self.mass_kg is None else float(self.mass_kg),
            "friction_table": float(document["friction"]["table"]) if self.friction_table is None else float(self.friction_table),
            "friction_pusher": float(document["friction"]["pusher"]) if self.friction_pusher is None else float(self.friction_pusher),
        }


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
    """The built diagram and the handles an execution needs.

    Attributes:
        diagram, plant: the Drake diagram and its MultibodyPlant.
        slider: the slider body.
        robot: the robot (:class:`~contactplan.sim.finger.FingerRobot` or
            :class:`~contactplan.sim.arm.IiwaRobot`).
        command: the :class:`~contactplan.sim.command.PusherCommand` system.
        ramp: the diagram's input port of the closed loop's command ramp, or None (open loop).
        visualizer: the MeshcatVisualizer, or None.
    """

    diagram: object
    plant: object
    slider: object
    robot: object
    command: object
    ramp: object
    visualizer: object = None


def proximity(mu: float, kind: str | None, config: SimConfig, modulus_pa: float | None = None):
    """Proximity properties: friction ``mu``, and ``kind`` "compliant" / "rigid" hydroelastic or
    None (point contact); a compliant geometry gets ``modulus_pa`` (default the slider's)."""
    from pydrake.geometry import (
        AddCompliantHydroelasticProperties,
        AddContactMaterial,
        AddRigidHydroelasticProperties,
        ProximityProperties,
    )
    from pydrake.multibody.plant import CoulombFriction

    props = ProximityProperties()
    AddContactMaterial(friction=CoulombFriction(mu, mu), properties=props)
    props.AddProperty("material", "relaxation_time", float(config.relaxation_time_s))
    if kind is None:
        props.AddProperty("material", "point_contact_stiffness", float(config.point_contact_stiffness_n_per_m))
    if kind == "compliant":
        AddCompliantHydroelasticProperties(
            resolution_hint=0.01,
            hydroelastic_modulus=config.hydroelastic_modulus_pa if modulus_pa is None else modulus_pa,
            properties=props,
        )
        props.AddProperty("material", "hunt_crossley_dissipation", config.hunt_crossley_dissipation_s_per_m)
    elif kind == "rigid":
        AddRigidHydroelasticProperties(properties=props)
    return props


def _add_slider(plant, document: dict, config: SimConfig, mass: float, mu_slider: float):
    from pydrake.geometry import Box, Convex, Sphere
    from pydrake.math import RigidTransform, RotationMatrix
    from pydrake.multibody.tree import RotationalInertia, SpatialInertia

    height = config.slider_height_m
    area, i_x, i_y = planar_second_moments(np.asarray(document["slider"]["vertices"], dtype=float))
    density = mass / area
    inertia = RotationalInertia(
        density * i_x + mass * height**2 / 12, density * i_y + mass * height**2 / 12, density * (i_x + i_y)
    )
    slider = plant.AddRigidBody("slider", SpatialInertia.MakeFromCentralInertia(mass, np.zeros(3), inertia))
    parts = [np.asarray(part, dtype=float) for part in document["slider"]["parts"]]
    boxes = [rectangle(part) for part in parts]
    colour = np.array([0.2, 0.45, 0.8, 1.0])
    if all(box is not None for box in boxes):
        for k, (centre, size, angle) in enumerate(boxes):
            pose = RigidTransform(RotationMatrix.MakeZRotation(angle), [centre[0], centre[1], 0.0])
            plant.RegisterCollisionGeometry(slider, pose, Box(size[0], size[1], height), f"slider_part_{k}", proximity(mu_slider, "compliant", config))
            plant.RegisterVisualGeometry(slider, pose, Box(size[0], size[1], height), f"slider_visual_{k}", colour)
        return slider
    lift = 2 * config.support_radius_m
    for k, part in enumerate(parts):
        ring = np.ones((len(part), 1))
        points = np.vstack([np.hstack([part, (lift - 0.5 * height) * ring]), np.hstack([part, 0.5 * height * ring])]).T
        shape = Convex(np.asfortranarray(points), f"slider_part_{k}")
        plant.RegisterCollisionGeometry(slider, RigidTransform(), shape, f"slider_part_{k}", proximity(mu_slider, None, config))
        plant.RegisterVisualGeometry(slider, RigidTransform(), shape, f"slider_visual_{k}", colour)
    for k, point in enumerate(support_points(parts, config.support_spacing_m)):
        plant.RegisterCollisionGeometry(
            slider,
            RigidTransform([point[0], point[1], config.support_radius_m - 0.5 * height]),
            Sphere(config.support_radius_m),
            f"support_{k}",
            proximity(mu_slider, None, config),
        )
    return slider


def make_robot(config: SimConfig, start_q=None):
    """The robot of ``config.robot``; ``start_q``: the arm's joint positions at the start (iiwa)."""
    if config.robot == "finger":
        from contactplan.sim.finger import FingerRobot

        return FingerRobot(config)
    from contactplan.sim.arm import IiwaRobot

    return IiwaRobot(config, start_q)


def build_scene(document: dict, config: SimConfig, trajectory=None, robot=None, meshcat=None) -> Scene:
    """Build the scene for plan ``document``. ``trajectory``: the pusher's desired path p_WP(t),
    a pydrake trajectory (open loop), or None for a command ramp set by a controller
    (``Scene.ramp``); ``robot``: from :func:`make_robot` (default: ``config.robot``'s);
    ``meshcat``: a pydrake Meshcat to draw the scene in (and record it)."""
    from pydrake.geometry import Box, MeshcatVisualizer, MeshcatVisualizerParams, Role
    from pydrake.math import RigidTransform
    from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
    from pydrake.systems.framework import DiagramBuilder

    from contactplan.sim.command import PusherCommand

    world = config.world(document)
    friction = geometry_friction(world["friction_table"], world["friction_pusher"])
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlant(
        MultibodyPlantConfig(
            time_step=config.time_step_s,
            contact_model="hydroelastic_with_fallback",
            discrete_contact_approximation="sap",
        ),
        builder,
    )
    top = RigidTransform([0.0, 0.0, -0.5 * TABLE_THICKNESS_M])
    table = Box(TABLE_SIDE_M, TABLE_SIDE_M, TABLE_THICKNESS_M)
    plant.RegisterCollisionGeometry(plant.world_body(), top, table, "table", proximity(friction["table"], "rigid", config))
    plant.RegisterVisualGeometry(plant.world_body(), top, table, "table_visual", np.array([0.75, 0.7, 0.62, 1.0]))
    slider = _add_slider(plant, document, config, world["mass_kg"], friction["slider"])
    robot = robot or make_robot(config)
    finger = proximity(friction["pusher"], "compliant", config, config.finger_modulus_pa) if config.finger_modulus_pa else proximity(friction["pusher"], None, config)
    robot.add(plant, document, finger)
    plant.Finalize()
    command = builder.AddSystem(PusherCommand(trajectory))
    ramp = None if trajectory is not None else builder.ExportInput(command.get_input_port(), "pusher_ramp")
    robot.connect(builder, plant, command.get_output_port())
    visualizer = None
    if meshcat is not None:
        params = MeshcatVisualizerParams(role=Role.kIllustration, publish_period=1.0 / 30.0)
        visualizer = MeshcatVisualizer.AddToBuilder(builder, scene_graph, meshcat, params)
        meshcat.SetCameraPose(np.array([-0.9, -1.1, 1.2]), np.array([0.0, 0.0, 0.1]))
    diagram = builder.Build()
    diagram_ramp = diagram.get_input_port(ramp) if ramp is not None else None
    return Scene(diagram, plant, slider, robot, command, diagram_ramp, visualizer)
