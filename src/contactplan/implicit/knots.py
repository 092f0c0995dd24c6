"""Symbolic quantities of one knot of a transcription (non-dimensional)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


def pose_xy(pose) -> tuple:
    """(x, y) of a :class:`BodyKnot`."""
    return (pose.x, pose.y)


def dot(a, b):
    """aᵀb for two 2-vectors (plain arithmetic: safe for symbolic entries)."""
    return a[0] * b[0] + a[1] * b[1]


@dataclass
class BodyKnot:
    """Symbolic pose of one box at one knot (non-dimensional)."""

    x: object
    y: object
    c: object
    s: object

    def rotate(self, v) -> np.ndarray:
        """R(c, s) v."""
        return np.array([self.c * v[0] - self.s * v[1], self.s * v[0] + self.c * v[1]], dtype=object)

    def point(self, r) -> np.ndarray:
        """p_WB + R r for a body-frame point r."""
        rx, ry = self.rotate(r)
        return np.array([self.x + rx, self.y + ry], dtype=object)


@dataclass
class ContactKnot:
    """Symbolic quantities of one contact at one knot (non-dimensional)."""

    lambda_n: object
    lambda_f: np.ndarray
    gamma: object
    phi: object
    v_rel: object
    force_W: np.ndarray
    torque: object
    point_W: np.ndarray

    @property
    def lambda_t(self):
        return self.lambda_f[0] - self.lambda_f[1]


@dataclass
class Knot:
    """Everything at knot k.

    ``variables`` are its decision variables; ``interface`` the subset that constraints
    or costs coupling it with knot k+1 use (poses, finger positions).
    """

    bodies: dict[str, BodyKnot] = field(default_factory=dict)
    fingers: dict[str, np.ndarray] = field(default_factory=dict)
    finger_in_body: dict[str, np.ndarray] = field(default_factory=dict)
    joints: dict[str, tuple] = field(default_factory=dict)
    contacts: dict[str, ContactKnot] = field(default_factory=dict)
    variables: list = field(default_factory=list)
    interface: list = field(default_factory=list)
