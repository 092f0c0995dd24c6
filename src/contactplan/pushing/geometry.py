"""Slider geometry: convex polygons, unions of convex parts, faces and signed distance.

Conventions: slider frame S has its origin at the area centroid; vertices are stored
counter-clockwise; face i runs from vertex i to vertex i+1 of the outline and its
outward normal is the edge direction rotated by −90°.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import cached_property
from importlib import resources
from pathlib import Path

import numpy as np

from contactplan.errors import GeometryError, InputError, check_finite

_EPS = 1e-12


def _cross(a: np.ndarray, b: np.ndarray) -> float | np.ndarray:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def rotation_matrix(c, s) -> np.ndarray:
    """[[c, −s], [s, c]]: the rotation of cosine ``c`` and sine ``s`` (numbers or pydrake
    expressions)."""
    return np.array([[c, -s], [s, c]])


def rotation(theta: float) -> np.ndarray:
    """R(θ), e.g. R_WS of a slider at heading θ."""
    return rotation_matrix(np.cos(theta), np.sin(theta))


def face_normals(vertices: np.ndarray) -> np.ndarray:
    """(N, 2) outward unit normals of the faces v_i → v_{i+1} of a counter-clockwise polygon
    (each edge direction rotated by −90°)."""
    v = np.asarray(vertices, dtype=float)
    edges = np.roll(v, -1, axis=0) - v
    normals = np.column_stack([edges[:, 1], -edges[:, 0]])
    return normals / np.linalg.norm(normals, axis=1, keepdims=True)


def signed_area(vertices: np.ndarray) -> float:
    """Shoelace area: positive for counter-clockwise vertices."""
    v = np.asarray(vertices, dtype=float)
    return 0.5 * float(np.sum(_cross(v, np.roll(v, -1, axis=0))))


def polygon_centroid(vertices: np.ndarray) -> np.ndarray:
    """Area centroid of a simple polygon."""
    v = np.asarray(vertices, dtype=float)
    w = np.roll(v, -1, axis=0)
    c = _cross(v, w)
    area = 0.5 * np.sum(c)
    return np.sum((v + w) * c[:, None], axis=0) / (6.0 * area)


def _segments_cross(p1, p2, q1, q2) -> bool:
    """True if segments p1p2 and q1q2 intersect in their interiors."""
    d1 = _cross(p2 - p1, q1 - p1)
    d2 = _cross(p2 - p1, q2 - p1)
    d3 = _cross(q2 - q1, p1 - q1)
    d4 = _cross(q2 - q1, p2 - q1)
    return d1 * d2 < -_EPS and d3 * d4 < -_EPS


def validate_simple_polygon(vertices, what: str = "polygon") -> np.ndarray:
    """Return the vertices as a CCW (n, 2) array, or raise :class:`GeometryError`.

    Rejects fewer than 3 vertices, NaN, repeated or collinear consecutive vertices,
    zero area and self-intersection.
    """
    try:
        v = np.asarray(vertices, dtype=float)
    except (TypeError, ValueError) as exc:
        raise GeometryError(f"{what} vertices must be a list of [x, y] pairs: {exc}") from None
    if v.ndim != 2 or v.shape[1] != 2 or v.shape[0] < 3:
        raise GeometryError(f"{what} needs at least 3 vertices [x, y]; got shape {v.shape}.")
    check_finite("vertices", v, what)
    n = len(v)
    edges = np.roll(v, -1, axis=0) - v
    lengths = np.linalg.norm(edges, axis=1)
    scale = max(float(np.max(np.abs(v))), _EPS)
    if np.any(lengths < 1e-9 * scale):
        i = int(np.argmin(lengths))
        raise GeometryError(f"{what} is degenerate: vertex {i} {v[i].tolist()} is repeated.")
    turns = _cross(edges, np.roll(edges, -1, axis=0)) / (lengths * np.roll(lengths, -1))
    if np.any(np.abs(turns) < 1e-9):
        i = int((np.argmin(np.abs(turns)) + 1) % n)
        raise GeometryError(f"{what} is degenerate: vertex {i} {v[i].tolist()} is collinear with its neighbours.")
    for i in range(n):
        for j in range(i + 2, n):
            if i == 0 and j == n - 1:
                continue
            if _segments_cross(v[i], v[(i + 1) % n], v[j], v[(j + 1) % n]):
                raise GeometryError(
                    f"{what} is self-intersecting: edge {i} crosses edge {j} (vertices {v.tolist()})."
                )
    area = signed_area(v)
    if abs(area) < 1e-9 * scale**2:
        raise GeometryError(f"{what} has zero area (vertices {v.tolist()}).")
    return v if area > 0 else v[::-1].copy()


def validate_convex_polygon(vertices, what: str = "convex polygon") -> np.ndarray:
    """Like :func:`validate_simple_polygon`, and also require convexity."""
    v = validate_simple_polygon(vertices, what)
    edges = np.roll(v, -1, axis=0) - v
    turns = _cross(edges, np.roll(edges, -1, axis=0))
    if np.any(turns < 0):
        i = int((np.argmin(turns) + 1) % len(v))
        raise GeometryError(
            f"{what} is not convex: the interior angle at vertex {i} {v[i].tolist()} exceeds 180°; "
            "give a non-convex slider as a union of convex parts."
        )
    return v


@dataclass(frozen=True)
class Slider:
    """A rigid planar slider: a union of convex parts with a simple outline.

    Attributes:
        name: label used in plan files.
        parts: convex parts, each a CCW (n_i, 2) array in metres, slider frame S
            (origin at the area centroid of the union).
        outline: CCW boundary of the union, (N_F, 2) array; face i joins vertex i
            to vertex i+1.
    """

    name: str
    parts: tuple[np.ndarray, ...]
    outline: np.ndarray

    @classmethod
    def convex(cls, name: str, vertices, recenter: bool = True) -> "Slider":
        """A convex slider; vertices are re-centred on the area centroid if asked."""
        v = validate_convex_polygon(vertices, f"slider {name!r}")
        if recenter:
            v = v - polygon_centroid(v)
        return cls(name=name, parts=(v,), outline=v)

    @classmethod
    def union(cls, name: str, parts, recenter: bool = True) -> "Slider":
        """A (possibly non-convex) slider given as a union of convex parts.

        The parts must overlap or share edges so that their union is one simple
        polygon without holes.
        """
        from shapely.geometry import Polygon
        from shapely.ops import unary_union

        if not isinstance(parts, (list, tuple)) or len(parts) == 0:
            raise GeometryError(f"slider {name!r} needs a non-empty list of convex parts.")
        convex_parts = [validate_convex_polygon(p, f"part {k} of slider {name!r}") for k, p in enumerate(parts)]
        merged = unary_union([Polygon(p).buffer(0) for p in convex_parts]).simplify(1e-12)
        if merged.geom_type != "Polygon" or len(merged.interiors) > 0:
            raise GeometryError(
                f"the parts of slider {name!r} do not form one connected polygon without holes."
            )
        outline = np.asarray(merged.exterior.coords, dtype=float)[:-1]
        outline = validate_simple_polygon(outline, f"outline of slider {name!r}")
        if recenter:
            centre = np.array([merged.centroid.x, merged.centroid.y])
            convex_parts = [p - centre for p in convex_parts]
            outline = outline - centre
        return cls(name=name, parts=tuple(convex_parts), outline=outline)

    @property
    def is_convex(self) -> bool:
        return len(self.parts) == 1

    @property
    def num_faces(self) -> int:
        return len(self.outline)

    def face(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """Endpoints (v_i, v_{i+1}) of face i in S."""
        return self.outline[i], self.outline[(i + 1) % self.num_faces]

    def face_normal(self, i: int) -> np.ndarray:
        """Outward unit normal n_i of face i in S."""
        return face_normals(np.stack(self.face(i)))[0]

    @cached_property
    def area(self) -> float:
        return float(self._shape.area)

    @cached_property
    def _shape(self):
        from shapely.geometry import Polygon

        return Polygon(self.outline)

    @cached_property
    def circumradius(self) -> float:
        """Largest distance from the origin of S to a vertex (m)."""
        return float(np.max(np.linalg.norm(self.outline, axis=1)))

    def distance(self, p_S: np.ndarray) -> float:
        """Signed distance from point p (slider frame) to the slider: < 0 inside."""
        from shapely.geometry import Point

        point = Point(float(p_S[0]), float(p_S[1]))
        d = self._shape.exterior.distance(point)
        return -d if self._shape.contains(point) else d

    def vertices_world(self, pose: np.ndarray) -> np.ndarray:
        """Outline vertices in W for the slider pose (x, y, θ)."""
        return self.outline @ rotation(pose[2]).T + np.asarray(pose[:2])

    def to_json(self) -> dict:
        return {
            "name": self.name,
            "vertices": self.outline.tolist(),
            "parts": [p.tolist() for p in self.parts],
        }


def _tee_parts() -> list[np.ndarray]:
    """The T: a 0.2 × 0.05 m bar on top of a 0.05 × 0.15 m stem."""
    bar = np.array([[-0.1, 0.15], [0.1, 0.15], [0.1, 0.2], [-0.1, 0.2]])
    stem = np.array([[-0.025, 0.0], [0.025, 0.0], [0.025, 0.15], [-0.025, 0.15]])
    return [bar, stem]


def _standard_vertices() -> dict[str, list]:
    text = resources.files("contactplan.data").joinpath("sliders.json").read_text()
    return json.loads(text)


STANDARD_SLIDERS = ("box", "sugar_box", "triangle", "convex_4", "convex_5", "tee")


def standard_slider(name: str) -> Slider:
    """One of the shipped sliders: box, sugar_box, triangle, convex_4, convex_5, tee."""
    if name not in STANDARD_SLIDERS:
        raise InputError(f"unknown slider {name!r}; choose one of {', '.join(STANDARD_SLIDERS)}.")
    if name == "tee":
        return Slider.union("tee", _tee_parts())
    return Slider.convex(name, _standard_vertices()[name])


def slider_from_json(data: dict, name: str | None = None) -> Slider:
    """A slider from ``{"vertices": [...]}`` (convex) or ``{"parts": [[...], ...]}``."""
    if not isinstance(data, dict) or ("vertices" in data) == ("parts" in data):
        raise InputError('a slider file holds exactly one of {"vertices": [[x, y], ...]} or {"parts": [...]}.')
    label = name or str(data.get("name", "custom"))
    if "vertices" in data:
        return Slider.convex(label, data["vertices"])
    return Slider.union(label, data["parts"])


def load_slider_file(path: str | Path) -> Slider:
    """Read a slider JSON file (see :func:`slider_from_json`)."""
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise InputError(f"cannot read slider file {str(path)!r}: {exc}") from None
    return slider_from_json(data, name=Path(path).stem)
