"""Sparse matrices as bare (row, column, value) triplets.

The programs parsed per vertex are small and many; ``scipy.sparse`` costs more in
checks than in arithmetic there, so they are kept as triplets and turned into one
``scipy.sparse`` matrix only for the whole relaxation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Coo:
    """A ``shape[0]`` × ``shape[1]`` matrix with entries data[k] at (row[k], col[k])
    (duplicates add up)."""

    row: np.ndarray
    col: np.ndarray
    data: np.ndarray
    shape: tuple[int, int]

    @staticmethod
    def empty(cols: int) -> Coo:
        return Coo(np.zeros(0, dtype=int), np.zeros(0, dtype=int), np.zeros(0), (0, cols))

    @staticmethod
    def dense(A, columns: np.ndarray, width: int) -> Coo:
        """The dense ``A`` with its columns placed at ``columns`` of a ``width``-wide matrix."""
        A = np.asarray(A, dtype=float).reshape(len(A), -1) if np.ndim(A) else np.zeros((0, 0))
        r, c = np.nonzero(A)
        return Coo(r, np.asarray(columns, dtype=int)[c], A[r, c], (A.shape[0], width))

    @staticmethod
    def stack(parts: list[Coo], cols: int) -> Coo:
        """The parts one below the other."""
        if not parts:
            return Coo.empty(cols)
        offsets = np.cumsum([0] + [p.shape[0] for p in parts])
        return Coo(
            np.concatenate([p.row + o for p, o in zip(parts, offsets)]),
            np.concatenate([p.col for p in parts]),
            np.concatenate([p.data for p in parts]),
            (int(offsets[-1]), cols),
        )

    def summed(self) -> Coo:
        """The same matrix with duplicate entries added up (and zeros dropped)."""
        key = self.row * self.shape[1] + self.col
        unique, inverse = np.unique(key, return_inverse=True)
        data = np.bincount(inverse, self.data, len(unique))
        keep = data != 0
        return Coo((unique // self.shape[1])[keep], (unique % self.shape[1])[keep], data[keep], self.shape)

    def rows(self, keep: np.ndarray) -> Coo:
        """The rows where ``keep`` (a boolean mask) holds, in order."""
        new = np.cumsum(keep) - 1
        sel = keep[self.row]
        return Coo(new[self.row[sel]], self.col[sel], self.data[sel], (int(keep.sum()), self.shape[1]))

    def scaled(self, factor: float) -> Coo:
        return Coo(self.row, self.col, self.data * factor, self.shape)

    def homogeneous(self, m: np.ndarray, width: int) -> Coo:
        """[m | self | 0] with ``width`` columns: the perspective M y + m φ (φ first)."""
        m = np.asarray(m, dtype=float)
        nz = np.flatnonzero(m)
        return Coo(
            np.concatenate([self.row, nz]),
            np.concatenate([self.col + 1, np.zeros(len(nz), dtype=int)]),
            np.concatenate([self.data, m[nz]]),
            (self.shape[0], width),
        )

    def matvec(self, x: np.ndarray) -> np.ndarray:
        return np.bincount(self.row, self.data * x[self.col], self.shape[0])

    def toarray(self) -> np.ndarray:
        out = np.zeros(self.shape)
        np.add.at(out, (self.row, self.col), self.data)
        return out
