"""Force–motion models of a slider sliding on the table under uniform pressure.

Units are the planner's non-dimensional ones: a wrench w = (f_x / f_max, f_y / f_max,
τ / (f_max ρ)) and a twist V = (v_x / ρ, v_y / ρ, ω) in the slider frame, ρ = τ_max / f_max.
A model gives the direction of the twist a wrench on the limit surface produces,
V ∝ ∇H(w), H the limit surface's gauge (H = 1 on the surface).

* :class:`EllipsoidalSurface`: H(w) = ‖w‖², the planner's model (V ∝ w).
* :class:`QuarticSurface`: H(w) = Σ c_m w^m over the 15 monomials of degree 4, fitted to
  the exact limit surface of the slider's parts under uniform pressure (Zhou, Bowers and
  Mason's convex polynomial force–motion model): for sampled twists V_i the exact friction
  wrench w_i = ∫ (v + ω × r)/‖v + ω × r‖ dA / A (by quadrature on a grid) is computed, and
  the coefficients solve, in least squares, H(w_i) = 1 and (I − V̂_i V̂_iᵀ) ∇H(w_i) = 0 (the
  gradient along the twist).
  Over the wrenches a pusher on a face can apply, its twist directions lie closer to the
  exact ones than the ellipsoid's on every shipped slider (measured in
  benchmarks/results/history.md, simulation).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

EXPONENTS = tuple(e for e in itertools.product(range(5), repeat=3) if sum(e) == 4)


@dataclass(frozen=True)
class EllipsoidalSurface:
    """H(w) = ‖w‖²: the twist direction is the wrench itself."""

    name = "ellipsoid"

    def gradient(self, w):
        """∇H(w) (up to the factor 2, which no caller needs); works on numbers and symbolic expressions."""
        return np.asarray(w)

    def gradient_along(self, w0: np.ndarray, w1: np.ndarray) -> np.ndarray:
        """(4, 3): ∇H(w0 + β w1) = Σ_k β^k G[k] (here linear in β)."""
        return np.array([w0, w1, np.zeros(3), np.zeros(3)], dtype=float)


@dataclass(frozen=True)
class QuarticSurface:
    """H(w) = Σ_m c_m w^m (degree 4); see module docstring.

    Attributes:
        coefficients: c_m for the monomials of ``EXPONENTS``.
        fit_error_deg: mean and largest angle between ∇H and the exact twist over the fit samples.
    """

    coefficients: tuple[float, ...]
    fit_error_deg: tuple[float, float]
    name = "quartic"

    @property
    def tensor(self) -> np.ndarray:
        """The symmetric T (3 × 3 × 3 × 3) with H(w) = T(w, w, w, w), so ∇H(w) = 4 T(·, w, w, w)."""
        cached = self.__dict__.get("_tensor")
        if cached is None:
            import math as _math

            cached = np.zeros((3, 3, 3, 3))
            for c, e in zip(self.coefficients, EXPONENTS):
                index = [d for d in range(3) for _ in range(e[d])]
                orders = set(itertools.permutations(index))
                multiplicity = _math.factorial(4) // int(np.prod([_math.factorial(k) for k in e]))
                for order in orders:
                    cached[order] += c / multiplicity
            object.__setattr__(self, "_tensor", cached)
        return cached

    def gradient_along(self, w0: np.ndarray, w1: np.ndarray) -> np.ndarray:
        """(4, 3): ∇H(w0 + β w1) = Σ_k β^k G[k], a cubic in β."""
        t = self.tensor
        return 4.0 * np.array([
            np.einsum("ijkl,j,k,l->i", t, w0, w0, w0),
            3.0 * np.einsum("ijkl,j,k,l->i", t, w1, w0, w0),
            3.0 * np.einsum("ijkl,j,k,l->i", t, w1, w1, w0),
            np.einsum("ijkl,j,k,l->i", t, w1, w1, w1),
        ])

    def gradient(self, w):
        """∇H(w); works on numbers and on pydrake symbolic expressions."""
        if all(isinstance(x, (int, float, np.floating)) for x in w):
            return 4.0 * np.einsum("ijkl,j,k,l->i", self.tensor, *(np.asarray(w, dtype=float),) * 3)
        w = list(w)
        out = [0, 0, 0]
        for c, e in zip(self.coefficients, EXPONENTS):
            for d in range(3):
                if e[d] == 0:
                    continue
                term = c * e[d]
                for k in range(3):
                    power = e[k] - (1 if k == d else 0)
                    for _ in range(power):
                        term = term * w[k]
                out[d] = out[d] + term
        return np.array(out, dtype=object if any(not isinstance(x, (int, float, np.floating)) for x in w) else float)

    def value(self, w) -> float:
        w = np.asarray(w, dtype=float)
        return float(sum(c * np.prod(w ** np.array(e)) for c, e in zip(self.coefficients, EXPONENTS)))


def _quadrature(parts, spacing_fraction: float = 0.01) -> np.ndarray:
    """Points of a square grid inside the union of ``parts`` (equal areas)."""
    from shapely.geometry import Polygon
    from shapely.ops import unary_union
    from shapely import contains_xy

    shape = unary_union([Polygon(np.asarray(p, dtype=float)) for p in parts])
    x0, y0, x1, y1 = shape.bounds
    step = spacing_fraction * max(x1 - x0, y1 - y0)
    xs, ys = np.meshgrid(np.arange(x0 + step / 2, x1, step), np.arange(y0 + step / 2, y1, step))
    inside = contains_xy(shape, xs.ravel(), ys.ravel())
    return np.column_stack([xs.ravel()[inside], ys.ravel()[inside]])


def exact_wrench(points: np.ndarray, twist: np.ndarray, rho: float) -> np.ndarray:
    """Non-dimensional wrench opposing the friction of uniform pressure over ``points`` (m, slider
    frame) for the non-dimensional twist ``twist``: ∫ (v + ω × r)/‖v + ω × r‖ dA / A, torque over ρ."""
    v = np.asarray(twist, dtype=float)
    velocity = rho * v[:2][None, :] + v[2] * np.column_stack([-points[:, 1], points[:, 0]])
    unit = velocity / (np.linalg.norm(velocity, axis=1, keepdims=True) + 1e-15)
    torque = np.mean(points[:, 0] * unit[:, 1] - points[:, 1] * unit[:, 0]) / rho
    return np.array([unit[:, 0].mean(), unit[:, 1].mean(), torque])


def _monomials(w: np.ndarray) -> np.ndarray:
    return np.array([np.prod(w ** np.array(e)) for e in EXPONENTS])


def _monomial_gradients(w: np.ndarray) -> np.ndarray:
    g = np.zeros((3, len(EXPONENTS)))
    for j, e in enumerate(EXPONENTS):
        for d in range(3):
            if e[d]:
                reduced = np.array(e) - np.eye(3, dtype=int)[d]
                g[d, j] = e[d] * np.prod(w ** reduced)
    return g


@lru_cache(maxsize=32)
def _fit(parts_key: tuple, rho: float, samples: int, seed: int) -> QuarticSurface:
    parts = [np.array(p) for p in parts_key]
    points = _quadrature(parts)
    rng = np.random.default_rng(seed)
    twists = rng.normal(size=(samples, 3))
    twists /= np.linalg.norm(twists, axis=1, keepdims=True)
    wrenches = np.array([exact_wrench(points, v, rho) for v in twists])
    # H(w_i) = 1, and ∇H(w_i) ∥ V_i written as (I − V_i V_iᵀ) ∇H(w_i) = 0 (linear in c).
    m = len(EXPONENTS)
    rows = np.zeros((4 * samples, m))
    rhs = np.zeros(4 * samples)
    weight = 0.3
    for i, (w, v) in enumerate(zip(wrenches, twists)):
        rows[4 * i] = _monomials(w)
        rhs[4 * i] = 1.0
        rows[4 * i + 1 : 4 * i + 4] = weight * (np.eye(3) - np.outer(v, v)) @ _monomial_gradients(w)
    solution = np.linalg.lstsq(rows, rhs, rcond=None)[0]
    surface = QuarticSurface(tuple(float(c) for c in solution[:m]), (0.0, 0.0))
    angles = []
    for w, v in zip(wrenches, twists):
        g = surface.gradient(w)
        angles.append(np.degrees(np.arccos(np.clip(g @ v / np.linalg.norm(g), -1.0, 1.0))))
    return QuarticSurface(surface.coefficients, (float(np.mean(angles)), float(np.max(angles))))


def quartic_surface(parts, rho: float, samples: int = 600, seed: int = 0) -> QuarticSurface:
    """The quartic fitted to the exact limit surface of ``parts`` (convex polygons, m, slider
    frame) under uniform pressure, in the units of length scale ``rho`` (m); cached."""
    key = tuple(tuple(map(tuple, np.round(np.asarray(p, dtype=float), 12))) for p in parts)
    return _fit(key, float(rho), samples, seed)
