"""Planar geometry shared by every subsystem: one angle convention, poses, quaternions.

Angles are radians wrapped to [-pi, pi). Pose functions take (x, y, theta) arrays
and broadcast over leading dimensions, so one call moves all the SLAM particles at
once; the scalar helpers take and return plain floats for the 1 kHz loops.
"""
import math
from typing import Any, Tuple, Union

import numpy as np
from numpy.typing import ArrayLike

from .reproducible import column

__all__ = ['wrap_angle', 'compose', 'inverse', 'relative', 'yaw_from_quaternion',
           'quaternion_from_yaw', 'point_segment_distance']

_TWO_PI = 2.0 * math.pi


def wrap_angle(a: Union[float, ArrayLike]) -> Union[float, np.ndarray]:
    """``a`` wrapped to [-pi, pi): a float for a float, an array for an array."""
    if isinstance(a, (float, int)):
        return (a + math.pi) % _TWO_PI - math.pi
    return (np.asarray(a) + np.pi) % _TWO_PI - np.pi


def compose(p: ArrayLike, q: ArrayLike) -> np.ndarray:
    """p (+) q: the pose q, given in the frame of pose p, expressed in p's parent frame."""
    p = np.asarray(p, dtype=float)
    q = np.asarray(q, dtype=float)
    th = column(p, 2)                     # contiguous: reproducible.py says why
    c, s = np.cos(th), np.sin(th)
    x = p[..., 0] + c * q[..., 0] - s * q[..., 1]
    y = p[..., 1] + s * q[..., 0] + c * q[..., 1]
    return np.stack([x, y, wrap_angle(p[..., 2] + q[..., 2])], axis=-1)


def inverse(p: ArrayLike) -> np.ndarray:
    """The pose that undoes ``p``: compose(p, inverse(p)) is the identity."""
    p = np.asarray(p, dtype=float)
    th = column(p, 2)                     # contiguous: reproducible.py says why
    c, s = np.cos(th), np.sin(th)
    x = -c * p[..., 0] - s * p[..., 1]
    y = s * p[..., 0] - c * p[..., 1]
    return np.stack([x, y, wrap_angle(-p[..., 2])], axis=-1)


def relative(p_from: ArrayLike, p_to: ArrayLike) -> np.ndarray:
    """The increment from ``p_from`` to ``p_to`` in the frame of ``p_from`` (odometry's u)."""
    return compose(inverse(p_from), p_to)


def yaw_from_quaternion(q: Any) -> float:
    """Yaw (rad) of a quaternion: an object with x, y, z, w (geometry_msgs) or a tuple
    (x, y, z, w)."""
    if hasattr(q, 'w'):
        x, y, z, w = q.x, q.y, q.z, q.w
    else:
        x, y, z, w = q
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def quaternion_from_yaw(yaw: float) -> Tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation by ``yaw`` (rad) about z."""
    return 0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw)


def point_segment_distance(px: ArrayLike, py: ArrayLike, segments: ArrayLike) -> np.ndarray:
    """Distance (m) from each point (px, py) to the nearest of ``segments`` (N x 4 rows
    x1, y1, x2, y2): shape of px broadcast, the minimum over the segments."""
    seg = np.asarray(segments, dtype=float).reshape(-1, 4)
    px = np.asarray(px, dtype=float)[..., None]
    py = np.asarray(py, dtype=float)[..., None]
    x1, y1, x2, y2 = seg[:, 0], seg[:, 1], seg[:, 2], seg[:, 3]
    dx, dy = x2 - x1, y2 - y1
    len2 = dx * dx + dy * dy
    t = np.where(len2 > 0.0, ((px - x1) * dx + (py - y1) * dy) / np.where(len2 > 0.0, len2, 1.0), 0.0)
    t = np.clip(t, 0.0, 1.0)
    return np.hypot(px - (x1 + t * dx), py - (y1 + t * dy)).min(axis=-1)
