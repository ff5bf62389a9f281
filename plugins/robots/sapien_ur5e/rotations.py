"""Quaternions in SAPIEN's (w, x, y, z) order <-> rotation matrices, through scipy."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation


def quat_to_matrix(q) -> np.ndarray:
    """3x3 rotation of a (w, x, y, z) quaternion (normalised first)."""
    return Rotation.from_quat(np.asarray(q, dtype=np.float64), scalar_first=True).as_matrix()


def yaw_matrix(yaw: float) -> np.ndarray:
    """3x3 rotation by ``yaw`` radians about the vertical (z) axis."""
    return Rotation.from_euler("z", float(yaw)).as_matrix()


def matrix_to_quat(m) -> np.ndarray:
    """(w, x, y, z) unit quaternion of a rotation matrix, with w >= 0."""
    return Rotation.from_matrix(np.asarray(m, dtype=np.float64)).as_quat(canonical=True, scalar_first=True)
