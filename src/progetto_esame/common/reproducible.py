"""Strided views made contiguous before numpy's vectorised transcendental functions.

Why: numpy (1.24 here, AVX512) computes cos, sin, exp, log, arctan2, hypot, power and
the like in SIMD loops whose last bits differ from libm's, and falls back to libm
whenever an input's memory span may overlap the output. For a strided view (a pose
array's angle column ``p[..., 2]``) that span is stride x length, which runs past the
view's last element: when the freshly allocated output lies just after the input's
array, the same call on the same values takes the libm loop. Which one is taken then
depends on the heap's layout, which in a node depends on its threads' timing: the
same seed gave results 1 ULP apart (the determinism rostest, session 18; measured:
92 of 138 cosines of one matcher call differed between two runs in one process).
With contiguous inputs the span is exact and the SIMD loop is always taken.
"""
import numpy as np
from numpy.typing import ArrayLike

__all__ = ['column', 'contiguous', 'hypot_xy']


def column(a: ArrayLike, k: int) -> np.ndarray:
    """``a[..., k]`` as a contiguous array (a copy): the shape is that of ``a[..., k]``,
    a 0-d array for a single row."""
    return np.asarray(a)[..., k].copy()


def hypot_xy(d: ArrayLike) -> np.ndarray:
    """Length of each (x, y): the first two entries of the last axis, in their unit."""
    return np.hypot(column(d, 0), column(d, 1))


def contiguous(a: ArrayLike) -> np.ndarray:
    """``a`` itself when its strides are the C order's, else a C-ordered copy with the
    same shape (unlike ``np.ascontiguousarray``, a 0-d array stays 0-d). numpy calls a
    view with a length-1 axis contiguous whatever that axis' stride; not here."""
    a = np.asarray(a)
    return a if a.size == 0 or a.strides == _c_strides(a.shape, a.itemsize) else a.copy()


def _c_strides(shape, itemsize: int) -> tuple:
    out, step = [], itemsize
    for n in reversed(shape):
        out.append(step)
        step *= n
    return tuple(reversed(out))
