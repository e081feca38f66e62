"""gmapping's scan matcher, for all particles at once.

Score of a pose: every end point e of the scan (base frame, placed with the pose)
looks up the field of its cell, the mean hit point m of the closest occupied cell
within ``kernelSize`` cells (see grid.py), and adds exp(-|e - m|^2 / sigma) (metres);
end points with no occupied cell near add nothing. With ``exact_score`` (the
extension of that name) the climb scores as gmapping's code does, each end point
against the closest mean hit point among the occupied cells of its own kernel
(kernels.py, compiled with numba): the released C++'s climb to the millimetre; over
seeds on the real logs its median is the field's, 2 of its 20 runs on orebro and fhw diverged (none of
the field's), at twice the CPU (docs/slam.md). The particle weights use the
log-likelihood of gmapping's likelihoodAndScore: each end point takes, among the
occupied cells of the kernel around its own cell, the mean hit point closest to it
(computed exactly per end point, not from the field) and adds -d^2 / lsigma, or
nullLikelihood / lsigma (nullLikelihood = -0.5) when no kernel cell is occupied.

No free-cell test. gmapping's code has one in form only: it offsets the candidate
cell by ``world2map(pfree - phit)``, which for a difference vector adds the map's
half size, so the "free" cell it checks lies half a map away and is unknown (the
test passes) on any map that does not reach there. This port used to apply a real
one (the matched cell's neighbour one cell back along the beam must not be
occupied); on real data, whose walls come out two cells thick under 2-4 cm of pose
spread, it counted 30-50 % of the beams of a scan at its true pose as misses, the
weights followed that noise and the filter drifted off even perfect odometry
(orebro, 30 particles: 7.8 m ATE with the test, 0.28 m without; docs/slam.md).
A faithful version of the intended test (per kernel cell) was no better there.
The former test stays as an extension, ``free_cell_test`` (off by default, on in
config/gmapping.yaml): on the simulator's thin, exact walls it keeps the best
particle from switching to one drawn a few cm off (mission_id1's saved map: precision
0.868 without it).

The pose is optimised by gmapping's greedy hill climbing: from the odometry guess,
try the six moves +-lstep in x and y (map frame) and +-astep in theta, take the
best if it beats the current score; when none does, halve the steps; stop after
``iterations`` halvings with no further gain. Every particle climbs in lockstep
(vectorised over particles, moves and beams); finished particles drop out. Then,
unlike gmapping, ``icp_iterations`` least-squares steps settle the pose where the
matched end points fit their mean hit points best (see ScanMatcher._refine; 0 gives
gmapping's climb alone).
"""
from typing import Optional, Tuple

import numpy as np
from numpy.typing import ArrayLike

from ..common.reproducible import column, hypot_xy
from .kernels import match_sums, match_sums_numpy

__all__ = ['ScanMatcher', 'NULL_LIKELIHOOD']

NULL_LIKELIHOOD = -0.5
_MOVES = np.array([[1, 0, 0], [-1, 0, 0], [0, -1, 0], [0, 1, 0], [0, 0, 1], [0, 0, -1]],
                  dtype=float)


class ScanMatcher:
    """Scores, likelihoods and hill-climbing optimisation against the particles' grids."""

    def __init__(self, grids, sigma=0.05, lsigma=0.075, lstep=0.05, astep=0.05,
                 iterations=5, max_loops=200, search_radius=1.0, icp_iterations=3,
                 prior_xy=0.0, prior_theta=0.0, tangential=0.3, fullness=0.1, kernel=1,
                 free_cell_test=False, exact_score=False):
        self.grids = grids
        self.sigma = float(sigma)
        self.lsigma = float(lsigma)
        self.lstep = float(lstep)
        self.astep = float(astep)
        self.iterations = int(iterations)
        self.max_loops = int(max_loops)
        self.search_radius = float(search_radius)   # m the climb may wander (lookup window)
        self.icp_iterations = int(icp_iterations)  # least-squares steps after the climb
        self.prior_xy = float(prior_xy)            # m: std of the odometry prior in them
        self.prior_theta = float(prior_theta)      # rad
        self.tangential = float(tangential)        # weight of the along-surface residual
        self.fullness = float(fullness)            # occupied: hits / visits > fullness
        self.kernel = int(kernel)                  # cells searched around an end point
        self.free_cell_test = bool(free_cell_test)  # the extension (see the module doc)
        self.exact_score = bool(exact_score)

    def _window(self, p, poses, pts, dirs=None):
        """The lookup window around the poses, the end points and the beams' unit
        directions (base frame, complex, cells); ``dirs`` None: from the base origin."""
        g = self.grids
        pc = ((pts[:, 0] + 1j * pts[:, 1]) / g.delta).astype(np.complex64)
        if dirs is None:
            pu = pts[:, 0] + 1j * pts[:, 1]
            pu = pu / np.maximum(np.abs(pu), 1e-12)
        else:
            dirs = np.asarray(dirs, dtype=float).reshape(-1, 2)
            pu = dirs[:, 0] + 1j * dirs[:, 1]
        radius = float(np.abs(pc).max()) + self.search_radius / g.delta + 2.0
        win = g.window(p, g.to_cells(poses[:, 0], poses[:, 1]), radius)
        win.lut256 = win.lut << 8
        return win, pc, pu

    def _sums(self, win, k, poses, pc, pu):
        """gmapping's (score, log-likelihood) of poses (n, m, 3) or (n, 3) of window rows
        ``k`` (n,), each of shape poses.shape[:-1] (kernels.py)."""
        g = self.grids
        shape = poses.shape[:-1]
        flat = np.ascontiguousarray(poses.reshape(-1, 3), dtype=np.float64)
        krow = np.repeat(np.asarray(k, np.int64), flat.shape[0] // max(1, len(k)))
        centre = g.to_cells(flat[:, 0], flat[:, 1])
        # the compiled loop where the climb runs it; the numpy one for the likelihood
        # alone (once per update: not worth numba's memory)
        fn = match_sums() if self.exact_score else match_sums_numpy
        d2 = g.delta * g.delta
        sc, ll = fn(np.ascontiguousarray(centre.real - win.x0[krow]),
                    np.ascontiguousarray(centre.imag - win.y0[krow]),
                    np.ascontiguousarray(flat[:, 2]), krow,
                    np.ascontiguousarray(pc.real, dtype=np.float64),
                    np.ascontiguousarray(pc.imag, dtype=np.float64),
                    np.ascontiguousarray(pu.real, dtype=np.float64),
                    np.ascontiguousarray(pu.imag, dtype=np.float64),
                    win.lut, int(win.wt), int(win.W), win.x0, win.y0,
                    g.hits.reshape(-1), g.visits.reshape(-1), g.mean.reshape(-1),
                    int(self.kernel), float(self.fullness), d2 / self.sigma, d2 / self.lsigma,
                    NULL_LIKELIHOOD / self.lsigma, bool(self.free_cell_test))
        return sc.reshape(shape), ll.reshape(shape)

    def _residuals(self, win, k, poses, pc):
        """End point minus its cell's field point, (ex, ey) each (n, m, B), in cells,
        and the end points relative to the pose (rx, ry), for poses (n, m, 3) of
        window rows ``k`` (n,) and base-frame points ``pc`` (B,) (complex, cells)."""
        g = self.grids
        f32 = np.float32
        kk = k[:, None, None]
        x0 = win.x0.astype(f32)[kk]
        y0 = win.y0.astype(f32)[kk]
        centre = g.to_cells(poses[..., 0], poses[..., 1])
        # pose in window cells (float32: exact enough and several times faster)
        ox = (centre.real - win.x0[k][:, None]).astype(f32)[..., None]
        oy = (centre.imag - win.y0[k][:, None]).astype(f32)[..., None]
        th = column(poses, 2)                 # contiguous: common/reproducible.py says why
        c = np.cos(th).astype(f32)[..., None]
        s = np.sin(th).astype(f32)[..., None]
        px, py = np.ascontiguousarray(pc.real), np.ascontiguousarray(pc.imag)
        fx = c * px
        fx -= s * py
        fx += ox                                                    # (n, m, B)
        fy = s * px
        fy += c * py
        fy += oy
        # end points stay inside the window (optimize() keeps poses within search_radius),
        # so coordinates are >= 0 and truncation is floor
        ix = fx.astype(np.int32)
        iy = fy.astype(np.int32)
        tkey = (iy >> 4) + (k.astype(np.int32) * win.wt)[:, None, None]
        tkey *= win.wt
        tkey += ix >> 4
        inner = (iy & 15) << 4
        inner |= ix & 15
        flat = np.take(win.lut256, tkey)
        flat += inner
        f = np.take(g.field.reshape(-1), flat)
        ex = fx + x0 - f.real
        ey = fy + y0 - f.imag
        return ex, ey, fx - ox, fy - oy

    def _d2(self, win, k, poses, pc):
        """Squared distances (n, m, B) in cells^2 from end points to their cells' field."""
        ex, ey, _, _ = self._residuals(win, k, poses, pc)
        ex *= ex
        ey *= ey
        ex += ey
        return ex

    def _field_score(self, win, k, poses, pc):
        """The climb's score (n, m) of poses (n, m, 3): each end point against its own
        cell's field (the cached closest mean hit point, grid.py)."""
        if len(pc) == 0:
            return np.zeros(poses.shape[:-1])
        d2 = self._d2(win, k, poses, pc)
        d2 *= np.float32(-self.grids.delta ** 2 / self.sigma)
        return np.exp(d2, out=d2).sum(axis=-1).astype(np.float64)

    def _climb_score(self, win, k, poses, pc, pu):
        """Score (n, m) of poses (n, m, 3) the climb maximises."""
        if self.exact_score:
            return self._sums(win, k, poses, pc, pu)[0]
        return self._field_score(win, k, poses, pc)

    def score(self, p: ArrayLike, poses: ArrayLike, pts: ArrayLike,
              dirs: Optional[ArrayLike] = None) -> np.ndarray:
        """The match score (n, m) the climb maximises, of poses (n, m, 3) for particles
        p (n,): gmapping's exact one with ``exact_score``, else the field's."""
        p = np.asarray(p, np.int64)
        poses = np.asarray(poses, dtype=float)
        pts = np.asarray(pts, dtype=float).reshape(-1, 2)
        if len(pts) == 0:
            return np.zeros(poses.shape[:-1])
        win, pc, pu = self._window(p, poses[:, 0, :], pts, dirs)
        return self._climb_score(win, np.arange(len(p)), poses, pc, pu)

    def score_and_likelihood(self, p: np.ndarray, poses: np.ndarray, pts: np.ndarray,
                             dirs: Optional[ArrayLike] = None
                             ) -> Tuple[np.ndarray, np.ndarray]:
        """Score and log-likelihood (each (n,)) of one pose (n, 3) per particle, as
        gmapping's likelihoodAndScore (kernels.py: each end point's closest mean hit
        point among the counted cells of its kernel; nullLikelihood / lsigma for none)."""
        p = np.asarray(p, np.int64)
        poses = np.asarray(poses, dtype=float).reshape(-1, 3)
        pts = np.asarray(pts, dtype=float).reshape(-1, 2)
        if len(pts) == 0:
            z = np.zeros(len(p))
            return z, z.copy()
        win, pc, pu = self._window(p, poses, pts, dirs)
        return self._sums(win, np.arange(len(p)), poses, pc, pu)

    def optimize(self, p: ArrayLike, poses: ArrayLike, pts: ArrayLike,
                 prior: Optional[np.ndarray] = None,
                 dirs: Optional[ArrayLike] = None) -> Tuple[np.ndarray, np.ndarray]:
        """Hill-climbs every particle's pose; returns (poses (n, 3), scores (n,)).

        ``prior`` (n, 3): the poses the odometry predicts, weighed in the
        least-squares steps with ``prior_xy`` / ``prior_theta``."""
        p = np.asarray(p, np.int64)
        cur = np.array(poses, dtype=float).reshape(-1, 3)
        pts = np.asarray(pts, dtype=float).reshape(-1, 2)
        n = len(p)
        if len(pts) == 0 or n == 0:
            return cur, np.zeros(n)
        win, pc, pu = self._window(p, cur, pts, dirs)
        start = cur.copy()
        cur_score = self._climb_score(win, np.arange(n), cur[:, None, :], pc, pu)[:, 0]
        best = np.full(n, -np.inf)
        ld = np.full(n, self.lstep)
        ad = np.full(n, self.astep)
        refine = np.zeros(n, np.int64)
        active = np.arange(n)
        loops = 0
        while active.size and loops < self.max_loops:
            loops += 1
            a = active
            stuck = best[a] >= cur_score[a]
            refine[a] += stuck
            half = np.where(stuck, 0.5, 1.0)
            ld[a] *= half
            ad[a] *= half
            best[a] = cur_score[a]
            step = np.stack([ld[a], ld[a], ad[a]], 1)              # (na, 3)
            cands = cur[a, None, :] + _MOVES[None, :, :] * step[:, None, :]
            # the lookup window holds search_radius around the start: stay inside it
            off = cands[..., :2] - start[a, None, :2]
            far = hypot_xy(off) > self.search_radius
            if far.any():
                cands[..., :2] = np.where(far[..., None], cur[a, None, :2], cands[..., :2])
            sc = self._climb_score(win, a, cands, pc, pu)          # (na, 6)
            j = np.argmax(sc, axis=1)
            top = sc[np.arange(len(a)), j]
            up = top > cur_score[a]
            cur[a[up]] = cands[np.flatnonzero(up), j[up]]
            cur_score[a[up]] = top[up]
            keep = (cur_score[a] > best[a]) | (refine[a] < self.iterations)
            active = a[keep]
        if self.icp_iterations > 0:
            self._refine(win, cur, start, pc, prior)
            cur_score = self._climb_score(win, np.arange(n), cur[:, None, :], pc, pu)[:, 0]
        cur[:, 2] = (cur[:, 2] + np.pi) % (2 * np.pi) - np.pi
        return cur, cur_score

    def _refine(self, win, cur, start, pc, prior=None):
        """Gauss-Newton steps of least squares on the end points, in place on ``cur``.

        Over the beams whose end point has an occupied cell within the kernel (its
        cell's field, at most 1.5 cells away), the pose moves to minimise the squared
        distances between each end point and its cell's mean hit point: in full along
        the local surface normal, weighted by ``tangential`` (0.3) along the surface.
        gmapping's score is flat at the centimetre scale (exp(-d^2 / 0.05) changes by
        1 % over 2 cm), so its climb stops anywhere on a plateau about a cell wide;
        these steps (gmapping's code has an unused icpOptimize in the same spirit)
        settle the pose where the found end points fit best. The normals come from
        each end point's neighbours in the scan. Along a wall the mean hit points are
        a cell-spaced texture rather than a constraint: counted in full (point to
        point) they snap the pose to it, a random walk of a few cm per match that
        added up to 0.05-0.1 m over a mission; not at all (point to line) the pose
        wanders where the walls leave a direction free, and the slip bench's map got
        worse (precision 0.84 against 0.91). 0.3 measured best on both bench drives
        (clean 0.026 m, slip 0.048 m final error; point to point 0.055 and 0.071).
        With ``prior`` the odometry's predicted pose adds (pose - prior)^2 / s^2 to
        the sum (residuals count in cells, as if their std were one cell).
        """
        n = len(cur)
        k = np.arange(n)
        nb, ok_n = _scan_normals(pc)
        lim = 1.0                                                   # cells, rad/10 per step
        for _ in range(self.icp_iterations):
            ex, ey, rx, ry = (a[:, 0, :].astype(np.float64)
                              for a in self._residuals(win, k, cur[:, None, :], pc))
            w = (ex * ex + ey * ey < 2.25).astype(np.float64)
            th = column(cur, 2)
            c, s_ = np.cos(th)[:, None], np.sin(th)[:, None]
            nx = c * nb.real[None, :] - s_ * nb.imag[None, :]       # normals in the map frame
            ny = s_ * nb.real[None, :] + c * nb.imag[None, :]
            h = np.zeros((n, 3, 3))
            gvec = np.zeros((n, 3))
            # along the normal in full, along the surface with weight ``tangential``
            # (1 for end points without a normal: point-to-point)
            wt = w * np.where(ok_n, self.tangential, 1.0)[None, :]
            for ux, uy, ww in ((nx, ny, w), (-ny, nx, wt)):
                r = ux * ex + uy * ey                               # (n, B) cells
                jac = np.stack([ux, uy, uy * rx - ux * ry], -1)     # (n, B, 3)
                wj = ww[..., None] * jac                             # batched J^T W J, J^T W r
                h += np.matmul(wj.transpose(0, 2, 1), jac)
                gvec += np.matmul((ww * r)[:, None, :], jac)[:, 0, :]
            sw = w.sum(1)
            ok = sw >= 20
            if not ok.any():
                return
            if prior is not None and (self.prior_xy > 0.0 or self.prior_theta > 0.0):
                # 1 / std^2 (std in cells, rad); a std of 0 leaves that part out
                ixy = (self.grids.delta / self.prior_xy) ** 2 if self.prior_xy > 0.0 else 0.0
                ith = 1.0 / self.prior_theta ** 2 if self.prior_theta > 0.0 else 0.0
                d = cur - prior
                d[:, 2] = (d[:, 2] + np.pi) % (2 * np.pi) - np.pi
                h[:, 0, 0] += ixy
                h[:, 1, 1] += ixy
                h[:, 2, 2] += ith
                gvec[:, 0] += ixy * d[:, 0] / self.grids.delta
                gvec[:, 1] += ixy * d[:, 1] / self.grids.delta
                gvec[:, 2] += ith * d[:, 2]
            h[~ok] = np.eye(3)
            gvec[~ok] = 0.0
            step = -np.linalg.solve(h + 1e-6 * np.eye(3), gvec[..., None])[..., 0]
            step[:, :2] = np.clip(step[:, :2], -lim, lim)
            step[:, 2] = np.clip(step[:, 2], -0.1 * lim, 0.1 * lim)
            cur[:, 0] += step[:, 0] * self.grids.delta
            cur[:, 1] += step[:, 1] * self.grids.delta
            cur[:, 2] += step[:, 2]
            off = cur[:, :2] - start[:, :2]                         # stay in the window
            far = hypot_xy(off) > self.search_radius
            cur[far, :2] = start[far, :2] + off[far] / hypot_xy(off[far])[:, None] \
                * self.search_radius


def _scan_normals(pc, max_gap=3.0):
    """Unit normals (complex, base frame) of the scan's end points ``pc`` (complex, in
    cells, in beam order) from their two neighbours, and which are valid: both
    neighbours within ``max_gap`` cells (not across a corner's gap or a depth jump)."""
    pc = np.asarray(pc, np.complex128)
    nrm = np.zeros(len(pc), np.complex128)
    ok = np.zeros(len(pc), bool)
    if len(pc) < 3:
        return nrm, ok
    prev, nxt = np.roll(pc, 1), np.roll(pc, -1)
    d = nxt - prev
    length = np.abs(d)
    ok = (np.abs(pc - prev) < max_gap) & (np.abs(nxt - pc) < max_gap) & (length > 1e-6)
    ok[0] = ok[-1] = False
    nrm[ok] = 1j * d[ok] / length[ok]                        # d turned by +90 deg
    return nrm, ok
