"""gmapping's per-beam match: score and log-likelihood of poses, compiled with numba.

What ROS's openslam_gmapping computes in ``ScanMatcher::score`` and
``likelihoodAndScore`` (scanmatcher.h), for every pose of a batch: each end point e
of the scan looks at the (2 kernel + 1)^2 cells around its own; among those that are
occupied (hits / visits > fullness), the mean hit point closest to e gives d: the
score adds exp(-d^2 / sigma), the log-likelihood -d^2 / lsigma, or nullLikelihood /
lsigma when no cell is occupied. gmapping's code also asks each cell's "free cell"
to be free, but as released (openslam_gmapping 0.2.1, issue #25; the fix, PR #10, was
never merged) the free cell is taken at ``world2map(pfree - phit)``, which for a
difference vector adds the map's half size: a cell ~100 m away, unknown, so the test
passes and does nothing. It is left out here. With the matcher's ``exact_score`` the
port's hill climb is the released C++'s to the millimetre (docs/slam.md).

``match_sums()`` returns the compiled loop (numba, Debian's python3-numba, imported on
first use: LLVM adds ~80 MB to the process, so the default field score, which needs
the match once per update only, stays with numpy); without numba it returns the same
arithmetic vectorised in numpy (``match_sums_numpy``, several times slower, and the
reference the unit tests hold the compiled loop to).

Coordinates are the matcher's window cells (grid.Window): a pose is (ox, oy, theta)
with ox, oy in cells of its window row ``krow``, end points and beam directions are
in the base frame (cells, unit vectors).
"""
import math

import numpy as np

from ..common.reproducible import contiguous

__all__ = ['match_sums', 'match_sums_numpy', 'have_numba']

_TB = 4                                     # grid.TILE_BITS
_TM = 15                                    # grid.TILE - 1


def _match_sums_py(ox, oy, th, krow, pcx, pcy, ux, uy, lut, wt, W, x0, y0, hits, visits,
                   mean, kernel, fullness, sc_gain, ll_gain, null_ll, front_test):
    """(score (M,), log-likelihood (M,)) of M poses; see the module docstring.

    ``sc_gain`` = delta^2 / sigma and ``ll_gain`` = delta^2 / lsigma turn squared
    distances in cells into gmapping's exponents; ``front_test``: the extension
    ``free_cell_test`` (a beam whose matched mean hit point has an occupied cell one
    cell back along the beam is a miss)."""
    M = ox.shape[0]
    B = pcx.shape[0]
    score = np.zeros(M)
    ll = np.zeros(M)
    for m in range(M):
        c = math.cos(th[m])
        s = math.sin(th[m])
        k = krow[m]
        ax = float(x0[k])
        ay = float(y0[k])
        row = k * wt
        sc = 0.0
        lsum = 0.0
        for b in range(B):
            ex = c * pcx[b] - s * pcy[b] + ox[m]
            ey = s * pcx[b] + c * pcy[b] + oy[m]
            dx = c * ux[b] - s * uy[b]
            dy = s * ux[b] + c * uy[b]
            ix = int(math.floor(ex))
            iy = int(math.floor(ey))
            best = np.inf
            bmx = 0.0
            bmy = 0.0
            for yy in range(-kernel, kernel + 1):
                cy = min(max(iy + yy, 0), W - 1)
                for xx in range(-kernel, kernel + 1):
                    cx = min(max(ix + xx, 0), W - 1)
                    f = (lut[(row + (cy >> _TB)) * wt + (cx >> _TB)] << (2 * _TB)) \
                        + ((cy & _TM) << _TB) + (cx & _TM)
                    h = float(hits[f])
                    if h <= 0.0 or h <= fullness * float(visits[f]):
                        continue
                    mx = mean[f].real - ax
                    my = mean[f].imag - ay
                    d2 = (mx - ex) * (mx - ex) + (my - ey) * (my - ey)
                    if d2 < best:
                        best = d2
                        bmx = mx
                        bmy = my
            if best < np.inf and front_test:
                fx = min(max(int(math.floor(bmx - dx)), 0), W - 1)
                fy = min(max(int(math.floor(bmy - dy)), 0), W - 1)
                q = (lut[(row + (fy >> _TB)) * wt + (fx >> _TB)] << (2 * _TB)) \
                    + ((fy & _TM) << _TB) + (fx & _TM)
                hq = float(hits[q])
                if hq > 0.0 and hq > fullness * float(visits[q]):
                    best = np.inf
            if best < np.inf:
                sc += math.exp(-best * sc_gain)
                lsum -= best * ll_gain
            else:
                lsum += null_ll
        score[m] = sc
        ll[m] = lsum
    return score, ll


_COMPILED = []


def have_numba() -> bool:
    """True when numba can be imported (then ``match_sums()`` is compiled)."""
    try:
        import numba  # noqa: F401
    except ImportError:
        return False
    return True


def match_sums():
    """The compiled ``_match_sums_py`` (numba, cached on disk), or ``match_sums_numpy``
    without numba."""
    if not _COMPILED:
        try:
            import numba
            _COMPILED.append(numba.njit(cache=True, nogil=True)(_match_sums_py))
        except ImportError:                 # pragma: no cover - setup installs numba
            _COMPILED.append(match_sums_numpy)
    return _COMPILED[0]


def match_sums_numpy(ox, oy, th, krow, pcx, pcy, ux, uy, lut, wt, W, x0, y0, hits, visits,
                     mean, kernel, fullness, sc_gain, ll_gain, null_ll, front_test):
    """The same as ``match_sums``, vectorised over poses and beams in numpy."""
    th = contiguous(th)                       # common/reproducible.py says why
    c, s = np.cos(th)[:, None], np.sin(th)[:, None]
    ex = c * pcx[None, :] - s * pcy[None, :] + ox[:, None]
    ey = s * pcx[None, :] + c * pcy[None, :] + oy[:, None]
    ix = np.floor(ex).astype(np.int64)
    iy = np.floor(ey).astype(np.int64)
    row = (krow * wt)[:, None]
    ax = x0[krow].astype(np.float64)[:, None]
    ay = y0[krow].astype(np.float64)[:, None]

    def flat(cy, cx):
        cy = np.clip(cy, 0, W - 1)
        cx = np.clip(cx, 0, W - 1)
        return (lut[(row + (cy >> _TB)) * wt + (cx >> _TB)] << (2 * _TB)) \
            + ((cy & _TM) << _TB) + (cx & _TM)

    best = np.full(ex.shape, np.inf)
    bmx = np.zeros(ex.shape)
    bmy = np.zeros(ex.shape)
    for yy in range(-kernel, kernel + 1):
        for xx in range(-kernel, kernel + 1):
            f = flat(iy + yy, ix + xx)
            h = hits[f].astype(np.float64)
            occ = (h > 0) & (h > fullness * visits[f])
            mx = mean[f].real - ax
            my = mean[f].imag - ay
            d2 = (mx - ex) ** 2 + (my - ey) ** 2
            better = occ & (d2 < best)
            best = np.where(better, d2, best)
            if front_test:                  # the matched point, for the test below
                bmx = np.where(better, mx, bmx)
                bmy = np.where(better, my, bmy)
    if front_test:
        dx = c * ux[None, :] - s * uy[None, :]      # the beams in the map frame
        dy = s * ux[None, :] + c * uy[None, :]
        q = flat(np.floor(bmy - dy).astype(np.int64), np.floor(bmx - dx).astype(np.int64))
        hq = hits[q].astype(np.float64)
        best = np.where(np.isfinite(best) & (hq > 0) & (hq > fullness * visits[q]),
                        np.inf, best)
    found = np.isfinite(best)
    d2 = np.where(found, best, 0.0)
    score = np.where(found, np.exp(-d2 * sc_gain), 0.0).sum(axis=1)
    ll = np.where(found, -d2 * ll_gain, null_ll).sum(axis=1)
    return score, ll
