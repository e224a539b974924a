"""Checks shared by the functions that take objective matrices."""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from revolt.errors import UsageError

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


def objective_matrix(values: Any, name: str = "F") -> FloatArray:
    """``values`` as a finite float matrix (points x objectives), or a UsageError."""
    matrix = np.asarray(values, dtype=np.float64)
    if matrix.ndim == 1 and matrix.size == 0:
        # An empty list has no shape to infer; it is an empty set of points.
        matrix = matrix.reshape(0, 0)
    if matrix.ndim != 2:
        raise UsageError(
            f"{name} must be a matrix of points x objectives (got shape {matrix.shape})"
        )
    if not np.all(np.isfinite(matrix)):
        raise UsageError(f"{name} must hold finite objective values (found NaN or infinity)")
    return matrix
