"""Planar poses (x, y, theta) as numpy arrays: composition, inverse, increments.

Every function broadcasts over leading dimensions, so one call moves all the
particles at once. Angles are radians, wrapped to [-pi, pi).
"""
import numpy as np

__all__ = ['wrap_angle', 'compose', 'inverse', 'relative']


def wrap_angle(a):
    """``a`` wrapped to [-pi, pi)."""
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi


def compose(p, q):
    """p (+) q: the pose q, given in the frame of pose p, expressed in p's parent frame."""
    p = np.asarray(p, dtype=float)
    q = np.asarray(q, dtype=float)
    c, s = np.cos(p[..., 2]), np.sin(p[..., 2])
    x = p[..., 0] + c * q[..., 0] - s * q[..., 1]
    y = p[..., 1] + s * q[..., 0] + c * q[..., 1]
    return np.stack([x, y, wrap_angle(p[..., 2] + q[..., 2])], axis=-1)


def inverse(p):
    """The pose that undoes ``p``: compose(p, inverse(p)) is the identity."""
    p = np.asarray(p, dtype=float)
    c, s = np.cos(p[..., 2]), np.sin(p[..., 2])
    x = -c * p[..., 0] - s * p[..., 1]
    y = s * p[..., 0] - c * p[..., 1]
    return np.stack([x, y, wrap_angle(-p[..., 2])], axis=-1)


def relative(p_from, p_to):
    """The increment from ``p_from`` to ``p_to`` in the frame of ``p_from`` (odometry's u)."""
    return compose(inverse(p_from), p_to)
