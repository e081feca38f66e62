"""The size of OpenBLAS's thread pool, read and set at run time (numpy's and scipy's BLAS).

OpenBLAS runs a matrix-vector product of a few thousand rows (``jac.T @ r``, ``X @ d``,
a 3 x 3 inverse) on every core, and its worker threads then busy-wait for the next call
before they sleep: on this machine each such product left 25-60 ms of CPU time charged
to the process (measured: CPU time during a 200 ms sleep after one call). A node that
does many small products (the QR detector's module grid) therefore spends most of its
CPU in those spinning threads; with one thread the products run on the caller's and
nothing spins. ``OPENBLAS_NUM_THREADS=1`` in the environment does the same, but only
before numpy is imported; :func:`limit_blas_threads` works at any time.
"""
import ctypes
from typing import Optional

__all__ = ['limit_blas_threads', 'blas_threads']

# the entry points of OpenBLAS's builds: Debian's, 64-bit-integer ones, scipy's wheels'
_SET = ('openblas_set_num_threads', 'openblas_set_num_threads64_',
        'scipy_openblas_set_num_threads64_')
_GET = ('openblas_get_num_threads', 'openblas_get_num_threads64_',
        'scipy_openblas_get_num_threads64_')


def _loaded_openblas() -> list:
    """The OpenBLAS shared libraries mapped into this process (numpy's, scipy's), as
    ctypes handles; [] when there is none (another BLAS, or not Linux)."""
    import numpy  # noqa: F401  (its BLAS is the one loaded)
    paths = []
    try:
        with open('/proc/self/maps') as maps:
            for line in maps:
                path = line.rsplit(None, 1)[-1] if '/' in line else ''
                if 'openblas' in path.lower() and '.so' in path and path not in paths:
                    paths.append(path)
    except OSError:
        return []
    libs = []
    for path in paths:
        try:
            libs.append(ctypes.CDLL(path))
        except OSError:
            continue
    return libs


def _entry(lib, names):
    """The first of ``names`` that ``lib`` exports, or None."""
    for name in names:
        fn = getattr(lib, name, None)
        if fn is not None:
            return fn
    return None


def blas_threads() -> Optional[int]:
    """The threads OpenBLAS uses now (the first loaded copy's), or None without OpenBLAS."""
    for lib in _loaded_openblas():
        fn = _entry(lib, _GET)
        if fn is not None:
            fn.restype = ctypes.c_int
            return int(fn())
    return None


def limit_blas_threads(threads: int = 1) -> Optional[int]:
    """Sets every loaded OpenBLAS to ``threads`` threads; returns the number the first
    one had (to restore it), or None when no OpenBLAS is loaded (nothing changed)."""
    if int(threads) < 1:
        raise ValueError('threads must be >= 1, got %r' % threads)
    before = None
    for lib in _loaded_openblas():
        get, put = _entry(lib, _GET), _entry(lib, _SET)
        if put is None:
            continue
        if before is None and get is not None:
            get.restype = ctypes.c_int
            before = int(get())
        put.argtypes = [ctypes.c_int]
        put(int(threads))
    return before
