"""The one rotation convention a model reads and writes: ``[roll, pitch, yaw]`` in degrees.

Angles are extrinsic rotations about the fixed world axes, applied X, then Y, then Z:
``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)`` (scipy's ``Rotation.from_euler("xyz", ..., degrees=True)``).
A Panda hand pointing straight down reads about ``[180, 0, yaw]``; turning it about the vertical
changes only ``yaw``. Quaternions stay inside the adapters: MuJoCo and SAPIEN store ``[w, x, y, z]``,
scipy and robosuite's observations ``[x, y, z, w]``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

CONVENTION = "[roll, pitch, yaw] in degrees, world frame, extrinsic X then Y then Z: R = Rz(yaw)·Ry(pitch)·Rx(roll)"
RPY_DECIMALS = 1


def rpy_to_matrix(rpy_deg: Sequence[float]) -> np.ndarray:
    """The rotation matrix of extrinsic XYZ angles in degrees."""
    roll, pitch, yaw = np.radians(np.asarray(rpy_deg, dtype=np.float64))
    cr, sr, cp, sp, cy, sy = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch), np.cos(yaw), np.sin(yaw)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def matrix_to_rpy(matrix: np.ndarray) -> np.ndarray:
    """Extrinsic XYZ angles in degrees, each in (-180, 180]; pitch in [-90, 90].

    At pitch ±90° (gimbal lock) roll and yaw are not separable: roll is reported as 0.
    """
    m = np.asarray(matrix, dtype=np.float64).reshape(3, 3)
    sp = float(np.clip(-m[2, 0], -1.0, 1.0))
    pitch = np.arcsin(sp)
    if abs(sp) < 1.0 - 1e-9:
        roll = np.arctan2(m[2, 1], m[2, 2])
        yaw = np.arctan2(m[1, 0], m[0, 0])
    else:  # cos(pitch) = 0
        roll = 0.0
        yaw = np.arctan2(-m[0, 1], m[1, 1])
    return _wrap(np.degrees([roll, pitch, yaw]))


def _wrap(angles: np.ndarray) -> np.ndarray:
    wrapped = (np.asarray(angles) + 180.0) % 360.0 - 180.0
    return np.where(wrapped == -180.0, 180.0, wrapped)


def quat_to_matrix(quat: Sequence[float], order: str = "wxyz") -> np.ndarray:
    """The rotation matrix of a quaternion given as ``wxyz`` (MuJoCo, SAPIEN) or ``xyzw`` (scipy)."""
    q = np.asarray(quat, dtype=np.float64)
    w, x, y, z = q if order == "wxyz" else q[[3, 0, 1, 2]]
    norm = np.sqrt(w * w + x * x + y * y + z * z)
    if norm == 0.0:
        return np.eye(3)
    w, x, y, z = w / norm, x / norm, y / norm, z / norm
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def matrix_to_quat(matrix: np.ndarray) -> np.ndarray:
    """The unit quaternion ``[w, x, y, z]`` (w >= 0) of a rotation matrix."""
    m = np.asarray(matrix, dtype=np.float64).reshape(3, 3)
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    if trace > 0:
        s = 2.0 * np.sqrt(trace + 1.0)
        q = [0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s]
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * np.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = [(m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s]
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * np.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = [(m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s]
    else:
        s = 2.0 * np.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = [(m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s]
    quat = np.asarray(q) / np.linalg.norm(q)
    return quat if quat[0] >= 0 else -quat


def angle_between(a: np.ndarray, b: np.ndarray) -> float:
    """The angle in degrees of the rotation that takes `a` to `b` (both 3x3)."""
    relative = np.asarray(a, dtype=np.float64).reshape(3, 3).T @ np.asarray(b, dtype=np.float64).reshape(3, 3)
    cosine = np.clip((np.trace(relative) - 1.0) / 2.0, -1.0, 1.0)
    return float(np.degrees(np.arccos(cosine)))


def rotation_vector(matrix: np.ndarray) -> np.ndarray:
    """The axis-angle vector (radians) of a rotation matrix."""
    m = np.asarray(matrix, dtype=np.float64).reshape(3, 3)
    angle = np.arccos(np.clip((np.trace(m) - 1.0) / 2.0, -1.0, 1.0))
    if angle < 1e-9:
        return np.zeros(3)
    if np.pi - angle < 1e-6:  # half turn: the axis is the matrix's dominant column of (m + I) / 2
        symmetric = (m + np.eye(3)) / 2.0
        axis = symmetric[:, int(np.argmax(np.diag(symmetric)))]
        return axis / np.linalg.norm(axis) * angle
    axis = np.array([m[2, 1] - m[1, 2], m[0, 2] - m[2, 0], m[1, 0] - m[0, 1]]) / (2.0 * np.sin(angle))
    return axis * angle


def step_toward(current: np.ndarray, goal: np.ndarray, max_angle_deg: float) -> np.ndarray:
    """`current` turned toward `goal` about their relative axis by at most `max_angle_deg`."""
    relative = rotation_vector(goal @ current.T)
    angle = float(np.linalg.norm(relative))
    limit = np.radians(max_angle_deg)
    if angle <= limit:
        return np.asarray(goal, dtype=np.float64).copy()
    return axis_angle_matrix(relative / angle * limit) @ current


def axis_angle_matrix(rotvec: np.ndarray) -> np.ndarray:
    """The rotation matrix of an axis-angle vector (radians), by Rodrigues' formula."""
    v = np.asarray(rotvec, dtype=np.float64)
    angle = float(np.linalg.norm(v))
    if angle < 1e-12:
        return np.eye(3)
    k = v / angle
    cross = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(angle) * cross + (1 - np.cos(angle)) * cross @ cross


def rpy(matrix: np.ndarray) -> list[float]:
    """A rotation as the model reads it: ``[roll, pitch, yaw]`` degrees, 1 decimal, no ``-0.0``."""
    angles = np.round(matrix_to_rpy(matrix), RPY_DECIMALS) + 0.0
    return [180.0 if v == -180.0 else float(v) for v in angles]


@dataclass(frozen=True)
class Pose:
    """A rigid transform (SE(3)): where a frame is (`position`, metres) and how it is turned (`rotation`,
    whose columns are the frame's axes), both in the parent frame.

    `a @ b` is `b` (given in `a`'s frame) in `a`'s parent; `a.inverse() @ b` is `b` seen from `a`;
    `a.point(p)` is the point `p` of `a`'s frame in the parent.
    """

    position: np.ndarray
    rotation: np.ndarray

    @classmethod
    def at(cls, position: Sequence[float], rpy_deg: Sequence[float] | None = None) -> Pose:
        """A pose from a position and, optionally, [roll, pitch, yaw] degrees (the state's `_rpy`)."""
        rotation = rpy_to_matrix(rpy_deg) if rpy_deg is not None else np.eye(3)
        return cls(np.asarray(position, dtype=float), rotation)

    def __matmul__(self, other: Pose) -> Pose:
        return Pose(self.position + self.rotation @ other.position, self.rotation @ other.rotation)

    def inverse(self) -> Pose:
        turned_back = self.rotation.T
        return Pose(-turned_back @ self.position, turned_back)

    def point(self, local: Sequence[float]) -> np.ndarray:
        return self.position + self.rotation @ np.asarray(local, dtype=float)
