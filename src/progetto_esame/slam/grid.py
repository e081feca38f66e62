"""The particles' occupancy grids, kept in shared copy-on-write tiles.

Every particle of a Rao-Blackwellized filter carries its own map, but the maps of
particles descending from one ancestor agree everywhere except where they wrote
since they split. So the grids are cut into tiles of 16 x 16 cells held in one
pool; each particle has a table of tile ids, particles share tiles freely, and a
particle that writes into a tile it shares first gets its own copy (copy-on-write,
like gmapping's shared map patches). Resampling copies tables, not cells.

Each cell keeps gmapping's point accumulator: ``visits`` (beams that reached or
crossed it), ``hits`` (beams that ended in it) and the running ``mean`` of the hit
points, so where the wall is is known to better than a cell; occupancy is
hits / visits. For the scan matcher each cell also caches its ``field``: the mean
hit point of the occupied cell, among those within ``kernel`` cells of it, closest
to its centre (EMPTY where there is none), refreshed wherever a scan changed the
map. 20 bytes a cell, 5 KiB a tile.

Units: inside this module points are complex numbers x + iy in *cells* from the
grid's anchor (the corner ``(xmin, ymin)`` given at construction); cell (cy, cx)
covers [cx, cx + 1) x [cy, cy + 1). Cell indices may become negative when the map
grows below the anchor.
"""
import math
from typing import Optional, Tuple

import numpy as np
from numpy.typing import ArrayLike

__all__ = ['TiledGrids', 'Window', 'TILE', 'EMPTY']

TILE_BITS = 4
TILE = 1 << TILE_BITS            # cells per tile side
TILE_CELLS = TILE * TILE
_MASK = TILE - 1
EMPTY = np.complex64(1.0e9 + 1.0e9j)   # field value where no occupied cell is near
MAX_CELLS = 8192                 # largest map side (cells) the grids may grow to
_SAT = 60000                     # counts are halved beyond this (uint16 cells)
_FIELDS = ('hits', 'visits', 'mean', 'field')
_DENSE_CELLS = 1 << 24           # most window cells one integrate() pass counts densely
_SCRATCH_CELLS = 1 << 20         # larger windows: the field refresh sorts instead of using
                                 # scratch arrays (those kept 2 x 128 MB resident on 80 m logs)
_MEAN_EPS = 0.02                 # cells: smaller moves of a mean hit point leave the field be


class Window:
    """A square of tiles around each of some particles, with their tile ids at hand.

    ``lut[(k * wt + row) * wt + col]`` is the pool id of tile (row, col) of the k-th
    particle's window; the window's first cell is (y0[k], x0[k]) in grid cells."""

    def __init__(self, which, tx0, ty0, wt, lut):
        self.which = which       # (P,) particle indices
        self.tx0, self.ty0 = tx0, ty0
        self.wt = wt             # tiles a side
        self.W = wt * TILE       # cells a side
        self.x0 = tx0 << TILE_BITS
        self.y0 = ty0 << TILE_BITS
        self.lut = lut           # (P * wt * wt,) int64

    def tile_key(self, k: np.ndarray, ly: np.ndarray, lx: np.ndarray) -> np.ndarray:
        """Index into ``lut`` of window cells (k, ly, lx)."""
        return (k * self.wt + (ly >> TILE_BITS)) * self.wt + (lx >> TILE_BITS)

    def flat(self, k: np.ndarray, ly: np.ndarray, lx: np.ndarray) -> np.ndarray:
        """Pool cell index (into the flattened pool arrays) of window cells (k, ly, lx)."""
        t = self.lut[self.tile_key(k, ly, lx)]
        return (t << (2 * TILE_BITS)) + ((ly & _MASK) << TILE_BITS) + (lx & _MASK)


class TiledGrids:
    """Occupancy grids (hits, visits, mean hit point, match field) of N particles."""

    def __init__(self, n_particles, delta, xmin, ymin, xmax, ymax, capacity=64):
        self.delta = float(delta)
        self.anchor = (float(xmin), float(ymin))
        ncx = max(1, int(math.ceil((xmax - xmin) / delta - 1e-9)))
        ncy = max(1, int(math.ceil((ymax - ymin) / delta - 1e-9)))
        self.ty0 = self.tx0 = 0          # table row 0 holds tile row ty0 (in tile units)
        self.tables = np.zeros((int(n_particles), -(-ncy // TILE), -(-ncx // TILE)), np.int64)
        # the grids may grow (like gmapping's map) up to MAX_CELLS a side around the
        # initial area's centre, never less than the initial area
        th, tw = self.tables.shape[1:]
        half = MAX_CELLS // 2
        cyc, cxc = th * TILE // 2, tw * TILE // 2
        self._limit = ((min(0, cyc - half), max(th * TILE, cyc + half)),
                       (min(0, cxc - half), max(tw * TILE, cxc + half)))
        cap = max(int(capacity), 2)
        self.hits = np.zeros((cap, TILE, TILE), np.uint16)
        self.visits = np.zeros((cap, TILE, TILE), np.uint16)
        self.mean = np.zeros((cap, TILE, TILE), np.complex64)
        self.field = np.full((cap, TILE, TILE), EMPTY, np.complex64)
        self.refcount = np.zeros(cap, np.int64)
        self.in_use = np.zeros(cap, bool)
        self.in_use[0] = True            # tile 0: the empty tile, never written
        self._free = list(range(cap - 1, 0, -1))
        self._scratch = np.zeros(0, np.int64)
        self._cscratch = np.zeros(0, np.complex64)

    # ------------------------------------------------------------ geometry
    @property
    def n_particles(self) -> int:
        return self.tables.shape[0]

    @property
    def shape(self) -> Tuple[int, int]:
        """(rows, cols) of the cells the tables cover."""
        return self.tables.shape[1] * TILE, self.tables.shape[2] * TILE

    @property
    def origin(self) -> Tuple[float, float]:
        """Map-frame (x, y) of the lower-left corner of the covered area."""
        return (self.anchor[0] + self.tx0 * TILE * self.delta,
                self.anchor[1] + self.ty0 * TILE * self.delta)

    def to_cells(self, x: ArrayLike, y: ArrayLike) -> np.ndarray:
        """Map-frame metres to grid coordinates (complex, cells from the anchor)."""
        inv = 1.0 / self.delta
        return ((np.asarray(x) - self.anchor[0]) * inv
                + 1j * (np.asarray(y) - self.anchor[1]) * inv)

    def tiles_in_use(self) -> int:
        """Number of allocated tiles (the empty tile excluded)."""
        return int(self.in_use.sum()) - 1

    def memory_bytes(self) -> int:
        """Bytes held by the pool and the tables."""
        return sum(a.nbytes for a in (self.hits, self.visits, self.mean, self.field,
                                      self.refcount, self.in_use, self.tables))

    def inside_limit(self, cy: ArrayLike, cx: ArrayLike) -> np.ndarray:
        """True for cells within the area the grids may grow to (MAX_CELLS a side)."""
        (ly0, ly1), (lx0, lx1) = self._limit
        return (cy >= ly0) & (cy < ly1) & (cx >= lx0) & (cx < lx1)

    def grow_to(self, cy_min: int, cy_max: int, cx_min: int, cx_max: int) -> None:
        """Enlarges every table so cells [cy_min, cy_max] x [cx_min, cx_max] are covered.

        The cells must lie inside the growth limit (see :meth:`inside_limit`)."""
        _, th, tw = self.tables.shape
        r0, r1 = (cy_min >> TILE_BITS) - self.ty0, (cy_max >> TILE_BITS) - self.ty0
        c0, c1 = (cx_min >> TILE_BITS) - self.tx0, (cx_max >> TILE_BITS) - self.tx0
        if r0 >= 0 and c0 >= 0 and r1 < th and c1 < tw:
            return
        (ly0, ly1), (lx0, lx1) = self._limit
        margin = 4                       # grow a few tiles at a time, like gmapping's resize
        room_r0 = self.ty0 - (ly0 >> TILE_BITS)
        room_c0 = self.tx0 - (lx0 >> TILE_BITS)
        room_r1 = ((ly1 - 1) >> TILE_BITS) - (self.ty0 + th - 1)
        room_c1 = ((lx1 - 1) >> TILE_BITS) - (self.tx0 + tw - 1)
        pad_r0 = min(margin - r0, room_r0) if r0 < 0 else 0
        pad_c0 = min(margin - c0, room_c0) if c0 < 0 else 0
        pad_r1 = min(r1 - th + 1 + margin, room_r1) if r1 >= th else 0
        pad_c1 = min(c1 - tw + 1 + margin, room_c1) if c1 >= tw else 0
        nth, ntw = th + pad_r0 + pad_r1, tw + pad_c0 + pad_c1
        new = np.zeros((self.tables.shape[0], nth, ntw), np.int64)
        new[:, pad_r0:pad_r0 + th, pad_c0:pad_c0 + tw] = self.tables
        self.tables = new
        self.ty0 -= pad_r0
        self.tx0 -= pad_c0

    def window(self, which: ArrayLike, centre: ArrayLike, radius: float) -> 'Window':
        """A :class:`Window` per particle ``which`` covering ``radius`` cells around
        ``centre`` (complex grid coordinates, one per particle)."""
        which = np.asarray(which, np.int64)
        centre = np.asarray(centre).reshape(-1)
        tx0 = np.floor(centre.real - radius).astype(np.int64) >> TILE_BITS
        ty0 = np.floor(centre.imag - radius).astype(np.int64) >> TILE_BITS
        wt = (int(math.ceil(2 * radius)) >> TILE_BITS) + 2
        _, th, tw = self.tables.shape
        rows = ty0[:, None] + np.arange(wt) - self.ty0          # (P, wt) table rows
        cols = tx0[:, None] + np.arange(wt) - self.tx0
        okr = (rows >= 0) & (rows < th)
        okc = (cols >= 0) & (cols < tw)
        lut = self.tables[which[:, None, None], np.where(okr, rows, 0)[:, :, None],
                          np.where(okc, cols, 0)[:, None, :]]
        lut = np.where(okr[:, :, None] & okc[:, None, :], lut, 0)
        return Window(which, tx0, ty0, wt, lut.reshape(-1))

    # ----------------------------------------------------------- tile pool
    def _alloc(self, n):
        """``n`` fresh tile ids (contents undefined), growing the pool when needed."""
        if len(self._free) < n:
            old = self.hits.shape[0]
            cap = max(2 * old, old + n - len(self._free) + 16)
            for name in _FIELDS:
                a = getattr(self, name)
                b = np.empty((cap,) + a.shape[1:], a.dtype)
                b[:old] = a
                setattr(self, name, b)
            self.refcount = np.concatenate([self.refcount, np.zeros(cap - old, np.int64)])
            self.in_use = np.concatenate([self.in_use, np.zeros(cap - old, bool)])
            self._free.extend(range(cap - 1, old - 1, -1))
        ids = np.array(self._free[len(self._free) - n:][::-1], np.int64)
        del self._free[len(self._free) - n:]
        self.in_use[ids] = True
        return ids

    def _release(self, ids):
        ids = np.unique(np.asarray(ids, np.int64))
        ids = ids[ids != 0]
        self.in_use[ids] = False
        self.refcount[ids] = 0
        self._free.extend(ids.tolist())

    def own(self, p: ArrayLike, r: ArrayLike, c: ArrayLike) -> np.ndarray:
        """Makes particle p the only owner of table entries (r, c) (unique triples).

        Shared tiles are copied, missing ones allocated empty. Returns the tile ids."""
        p, r, c = (np.asarray(a, np.int64) for a in (p, r, c))
        ids = self.tables[p, r, c]
        need = (ids == 0) | (self.refcount[ids] > 1)
        if need.any():
            old = ids[need]
            new = self._alloc(int(need.sum()))
            shared = old != 0
            src, dst = old[shared], new[shared]
            for name in _FIELDS:
                a = getattr(self, name)
                a[dst] = a[src]
            blank = new[~shared]
            self.hits[blank] = 0
            self.visits[blank] = 0
            self.mean[blank] = 0
            self.field[blank] = EMPTY
            if len(src):
                self.refcount -= np.bincount(src, minlength=len(self.refcount))
                dead = src[self.refcount[src] <= 0]
                if len(dead):
                    self._release(dead)
            self.refcount[new] = 1
            self.tables[p[need], r[need], c[need]] = new
            ids = ids.copy()
            ids[need] = new
        return ids

    def copy_particles(self, sources: ArrayLike) -> None:
        """Particle i takes the map of particle ``sources[i]`` (resampling): tables only."""
        self.tables = self.tables[np.asarray(sources, np.int64)]
        self.refcount = np.bincount(self.tables.reshape(-1),
                                    minlength=len(self.refcount)).astype(np.int64)
        self.refcount[0] = 0
        dead = np.flatnonzero(self.in_use & (self.refcount == 0))
        dead = dead[dead != 0]
        if len(dead):
            self._release(dead)

    def _own_window(self, win, keys):
        """Owns the window tiles ``keys`` (indices into win.lut) and updates the lut."""
        t = win.lut[keys]
        need = (t == 0) | (self.refcount[t] > 1)
        if not need.any():
            return
        keys = self._unique(keys[need], len(win.lut))
        k, rem = np.divmod(keys, win.wt * win.wt)
        row, col = np.divmod(rem, win.wt)
        win.lut[keys] = self.own(win.which[k], win.ty0[k] + row - self.ty0,
                                 win.tx0[k] + col - self.tx0)

    def _unique(self, keys, size):
        """The distinct values of non-negative ``keys`` < size, without sorting."""
        if len(self._scratch) < size:
            self._scratch = np.zeros(size, np.int64)
        idx = np.arange(len(keys))
        self._scratch[keys] = idx
        return keys[self._scratch[keys] == idx]

    # ----------------------------------------------------------- updates
    def integrate(self, which: ArrayLike, poses: ArrayLike, free_points: ArrayLike,
                  hit_points: ArrayLike, kernel: int, fullness: float,
                  outline: Optional[ArrayLike] = None) -> int:
        """Writes one laser scan into the grids of particles ``which`` at ``poses``.

        ``free_points`` (F, 2) and ``hit_points`` (H, 2) are in the base frame (m),
        ``poses`` (P, 3) map-frame poses. Each free sample adds a visit to its cell;
        each hit adds a hit and a visit and moves the cell's mean hit point. A cell
        hit by the scan gets no free visit from that same scan (a beam grazing a
        wall does not erase the wall another beam just hit). Then the matcher's field
        is refreshed around every cell whose occupancy or mean hit point changed.
        ``outline`` (base frame) may give points whose hull holds every sample (the
        laser and each beam's end), to find the scan's extent quickly. A particle
        whose scan would reach beyond the growth limit is skipped; returns the number
        of points dropped so."""
        which = np.asarray(which, np.int64)
        poses = np.asarray(poses, dtype=float).reshape(-1, 3)
        free_points = np.asarray(free_points, float).reshape(-1, 2)
        hit_points = np.asarray(hit_points, float).reshape(-1, 2)
        npts = len(free_points) + len(hit_points)
        if len(which) == 0 or npts == 0:
            return 0
        inv = 1.0 / self.delta
        allp = np.vstack([free_points, hit_points])
        if outline is None:
            outline = allp
        margin = 2 * int(kernel) + 3                     # cells the field refresh reaches
        radius = float(np.sqrt((allp ** 2).sum(1)).max()) * inv + margin
        centre = self.to_cells(poses[:, 0], poses[:, 1])
        # the cells the scan really covers (the window is a square around them)
        o = (np.asarray(outline, float)[:, 0] + 1j * np.asarray(outline, float)[:, 1]) * inv
        ext = centre[:, None] + np.exp(1j * poses[:, 2])[:, None] * o[None, :]
        lo_x = np.floor(ext.real.min(axis=1)).astype(np.int64) - margin
        hi_x = np.floor(ext.real.max(axis=1)).astype(np.int64) + margin
        lo_y = np.floor(ext.imag.min(axis=1)).astype(np.int64) - margin
        hi_y = np.floor(ext.imag.max(axis=1)).astype(np.int64) + margin
        keep = self.inside_limit(lo_y, lo_x) & self.inside_limit(hi_y, hi_x)
        dropped = int((~keep).sum()) * npts
        if not keep.all():               # a particle left the growth limit: skip its scan
            which, poses, centre = which[keep], poses[keep], centre[keep]
            lo_x, lo_y, hi_x, hi_y = lo_x[keep], lo_y[keep], hi_x[keep], hi_y[keep]
            if len(which) == 0:
                return dropped
        self.grow_to(int(lo_y.min()), int(hi_y.max()), int(lo_x.min()), int(hi_x.max()))
        side = (int(math.ceil(2 * radius)) >> TILE_BITS) + 2
        per = (side * TILE) ** 2                   # dense cells per particle's window
        if len(which) > 1 and len(which) * per > _DENSE_CELLS:
            # long beams (an 80 m laser: windows of 3000+ cells a side): a few particles
            # at a time, so the dense visit counts stay within _DENSE_CELLS
            step = max(1, _DENSE_CELLS // per)
            for i in range(0, len(which), step):
                dropped += self.integrate(which[i:i + step], poses[i:i + step], free_points,
                                          hit_points, kernel, fullness, outline)
            return dropped
        win = self.window(which, centre, radius)
        P, W, wt = len(which), win.W, win.wt
        rot = np.exp(1j * poses[:, 2]).astype(np.complex64)[:, None]
        org = (centre - (win.x0 + 1j * win.y0)).astype(np.complex64)[:, None]
        kbase = (np.arange(P, dtype=np.int64) * (W * W))[:, None]

        def local(q):                     # window coordinates (P, n) and dense keys
            z = org + rot * ((q[:, 0] + 1j * q[:, 1]) * inv).astype(np.complex64)
            lx = z.real.astype(np.int64)  # >= 0 inside the window: truncation = floor
            key = z.imag.astype(np.int64)
            key *= W
            key += lx
            key += kbase
            return z, key.reshape(-1)
        size = P * W * W
        if len(free_points):
            # the bulk of the work: float32 all the way (integers are exact below 2^24)
            c, s = rot.real, rot.imag
            qx = (free_points[:, 0] * inv).astype(np.float32)
            qy = (free_points[:, 1] * inv).astype(np.float32)
            fx = c * qx
            fx -= s * qy
            fx += org.real
            fy = s * qx
            fy += c * qy
            fy += org.imag
            np.floor(fx, out=fx)
            np.floor(fy, out=fy)
            fy *= np.float32(W)
            fy += fx
            fy += (np.arange(P, dtype=np.float32) * np.float32(W * W))[:, None]
            vis = np.bincount(fy.reshape(-1).astype(np.int64), minlength=size)
        else:
            vis = np.zeros(size, np.int64)
        if len(hit_points):
            hz, hkey = local(hit_points)
            ukey, inv_, cnt = np.unique(hkey, return_inverse=True, return_counts=True)
            hz = hz.reshape(-1)
            hsum = (np.bincount(inv_, weights=hz.real, minlength=len(ukey))
                    + 1j * np.bincount(inv_, weights=hz.imag, minlength=len(ukey)))
            vis[ukey] = cnt              # hit cells: no free visit from this scan
        seen = (vis > 0).reshape(P * wt, TILE, W).any(axis=1).reshape(P, wt, wt, TILE)
        tk, tr, tc = np.nonzero(seen.any(axis=3))
        keys = (tk * wt + tr) * wt + tc
        ids = self.own(which[tk], win.ty0[tk] + tr - self.ty0, win.tx0[tk] + tc - self.tx0)
        win.lut[keys] = ids
        dv = vis.reshape(P, wt, TILE, wt, TILE).transpose(0, 1, 3, 2, 4)[tk, tr, tc]
        v0 = self.visits[ids]
        v1 = dv                           # (T, 16, 16) int64, a fresh copy
        v1 += v0
        # cells that held hits may stop being occupied as their visits grow
        h0 = self.hits[ids]
        with_hits = np.flatnonzero(h0.reshape(len(ids), -1).max(axis=1))   # tiles
        nz = np.flatnonzero(h0[with_hits])
        nz = (with_hits[nz >> (2 * TILE_BITS)] << (2 * TILE_BITS)) + (nz & (TILE_CELLS - 1))
        hh = h0.reshape(-1)[nz].astype(np.float32)
        tog = nz[(hh > fullness * v0.reshape(-1)[nz]) & (hh <= fullness * v1.reshape(-1)[nz])]
        ti, rem = np.divmod(tog, TILE_CELLS)
        iy, ix = np.divmod(rem, TILE)
        chg_k = tk[ti]
        chg_y = (tr[ti] << TILE_BITS) + iy
        chg_x = (tc[ti] << TILE_BITS) + ix
        over = v1 > _SAT
        if over.any():                   # keep the ratio, halve the counts
            v1 = np.where(over, v1 // 2, v1)
            self.hits[ids] = np.where(over, h0 // 2, h0)
        self.visits[ids] = v1.astype(np.uint16)
        if len(hit_points):
            uk, rem = np.divmod(ukey, W * W)
            uy, ux = np.divmod(rem, W)
            f = win.flat(uk, uy, ux)
            hits, visits = self.hits.reshape(-1), self.visits.reshape(-1)
            mean = self.mean.reshape(-1)
            h_old = hits[f].astype(np.int64)
            h_new = h_old + cnt
            # running mean of the hit points, in grid cells from the anchor
            absz = win.x0[uk] + 1j * win.y0[uk]
            m_old = mean[f]
            m_new = ((m_old * h_old + hsum + absz * cnt) / h_new).astype(np.complex64)
            mean[f] = m_new
            v = visits[f]
            hits[f] = np.minimum(h_new, v).astype(np.uint16)
            # the field copies mean points: refresh around hit cells that became
            # occupied or whose mean moved by more than _MEAN_EPS cells
            was = (h_old > 0) & (h_old > fullness * (v - cnt))
            now = h_new > fullness * v
            new = ~was & now
            moved = was & (np.abs(m_new - m_old) > _MEAN_EPS)
            self.offer_to_field(win, uk[new], uy[new], ux[new], kernel)
            redo = self.offer_to_field(win, uk[moved], uy[moved], ux[moved], kernel,
                                       m_old[moved])
            self.refresh_field(win, *redo, kernel, fullness, around=False)
        self.refresh_field(win, chg_k, chg_y, chg_x, kernel, fullness)
        return dropped

    def integrate_hits(self, which: ArrayLike, poses: ArrayLike, hit_points: ArrayLike,
                       kernel: int, fullness: float) -> int:
        """Writes one scan's end points only into the grids of particles ``which``.

        gmapping's particle maps as slam_gmapping runs them (``setgenerateMap(false)``,
        ScanMatcher::registerScan): each end point within the usable range adds a hit
        and a visit to its cell and moves the cell's mean hit point; no free-space
        visits, so a cell once hit stays occupied and only its mean moves. Sparse: only
        the tiles holding end points are touched (copied from a shared parent), which
        is what keeps gmapping's per-particle memory small with 80 m beams. The map
        that is published comes from the best trajectory instead (processor.py).
        ``hit_points`` (H, 2) in the base frame (m), ``poses`` (P, 3) map-frame poses.
        Returns the number of points dropped (a particle beyond the growth limit)."""
        which = np.asarray(which, np.int64)
        poses = np.asarray(poses, dtype=float).reshape(-1, 3)
        hit_points = np.asarray(hit_points, float).reshape(-1, 2)
        if len(which) == 0 or len(hit_points) == 0:
            return 0
        inv = 1.0 / self.delta
        margin = 2 * int(kernel) + 3                     # cells the field refresh reaches
        q = (hit_points[:, 0] + 1j * hit_points[:, 1]) * inv
        centre = self.to_cells(poses[:, 0], poses[:, 1])
        z = centre[:, None] + np.exp(1j * poses[:, 2])[:, None] * q[None, :]   # (P, H) cells
        lo_x = np.floor(np.minimum(z.real.min(axis=1), centre.real)).astype(np.int64) - margin
        hi_x = np.floor(np.maximum(z.real.max(axis=1), centre.real)).astype(np.int64) + margin
        lo_y = np.floor(np.minimum(z.imag.min(axis=1), centre.imag)).astype(np.int64) - margin
        hi_y = np.floor(np.maximum(z.imag.max(axis=1), centre.imag)).astype(np.int64) + margin
        keep = self.inside_limit(lo_y, lo_x) & self.inside_limit(hi_y, hi_x)
        dropped = int((~keep).sum()) * len(hit_points)
        if not keep.all():
            which, centre, z = which[keep], centre[keep], z[keep]
            lo_x, lo_y, hi_x, hi_y = lo_x[keep], lo_y[keep], hi_x[keep], hi_y[keep]
            if len(which) == 0:
                return dropped
        self.grow_to(int(lo_y.min()), int(hi_y.max()), int(lo_x.min()), int(hi_x.max()))
        radius = float(np.abs(q).max()) + margin
        win = self.window(which, centre, radius)
        W = win.W
        P = len(which)
        lx = np.floor(z.real).astype(np.int64) - win.x0[:, None]
        ly = np.floor(z.imag).astype(np.int64) - win.y0[:, None]
        key = ((np.arange(P, dtype=np.int64)[:, None] * W + ly) * W + lx).reshape(-1)
        ukey, inv_, cnt = np.unique(key, return_inverse=True, return_counts=True)
        zf = z.reshape(-1)
        hsum = (np.bincount(inv_, weights=zf.real, minlength=len(ukey))
                + 1j * np.bincount(inv_, weights=zf.imag, minlength=len(ukey)))
        uk, rem = np.divmod(ukey, W * W)
        uy, ux = np.divmod(rem, W)
        self._own_window(win, np.unique(win.tile_key(uk, uy, ux)))
        f = win.flat(uk, uy, ux)
        hits, visits = self.hits.reshape(-1), self.visits.reshape(-1)
        mean = self.mean.reshape(-1)
        h_old = hits[f].astype(np.int64)
        v_old = visits[f].astype(np.int64)
        h_new = h_old + cnt
        v_new = v_old + cnt
        m_old = mean[f]
        m_new = ((m_old * h_old + hsum) / h_new).astype(np.complex64)
        mean[f] = m_new
        over = v_new > _SAT                              # keep the ratio, halve the counts
        h_new = np.where(over, h_new // 2, h_new)
        v_new = np.where(over, v_new // 2, v_new)
        hits[f] = h_new.astype(np.uint16)
        visits[f] = v_new.astype(np.uint16)
        was = (h_old > 0) & (h_old > fullness * v_old)
        now = h_new > fullness * v_new
        new = ~was & now
        moved = was & now & (np.abs(m_new - m_old) > _MEAN_EPS)
        self.offer_to_field(win, uk[new], uy[new], ux[new], kernel)
        redo = self.offer_to_field(win, uk[moved], uy[moved], ux[moved], kernel, m_old[moved])
        self.refresh_field(win, *redo, kernel, fullness, around=False)
        return dropped

    def offer_to_field(self, win: 'Window', k: np.ndarray, ly: np.ndarray, lx: np.ndarray,
                       kernel: int, old_mean: Optional[np.ndarray] = None):
        """Updates the field around window cells (k, ly, lx) whose mean hit point is
        new (they just became occupied) or moved from ``old_mean``.

        Each cell within ``kernel`` takes the new mean when it is closer to its centre
        than its current field point: exact for a cell that just became occupied, as
        the field is the nearest occupied mean over the neighbourhood. A cell whose
        field was the moved mean itself and now is farther away may have another
        nearest one: those are returned (k, y, x) for refresh_field(around=False)."""
        empty = np.zeros(0, np.int64)
        if len(k) == 0:
            return empty, empty, empty
        kr = int(kernel)
        offs = [(dy, dx) for dy in range(-kr, kr + 1) for dx in range(-kr, kr + 1)]
        keys = np.concatenate([win.tile_key(k, ly + dy, lx + dx) for dy, dx in offs])
        self._own_window(win, keys)
        field = self.field.reshape(-1)
        m = np.take(self.mean.reshape(-1), win.flat(k, ly, lx))
        x0 = (win.x0[k] + lx + 0.5).astype(np.float32)
        y0 = (win.y0[k] + ly + 0.5).astype(np.float32)
        redo = []
        for dy, dx in offs:                  # one offset at a time: no two writes collide
            fn = win.flat(k, ly + dy, lx + dx)
            cur = np.take(field, fn)
            cx, cy = x0 + np.float32(dx), y0 + np.float32(dy)
            new_d = (m.real - cx) ** 2 + (m.imag - cy) ** 2
            old_d = (cur.real - cx) ** 2 + (cur.imag - cy) ** 2
            better = new_d < old_d
            field[fn[better]] = m[better]
            if old_mean is not None:
                lost = ~better & (cur == old_mean)
                if lost.any():
                    redo.append((k[lost], ly[lost] + dy, lx[lost] + dx))
        if not redo:
            return empty, empty, empty
        return tuple(np.concatenate(a) for a in zip(*redo))

    def refresh_field(self, win: 'Window', k: np.ndarray, ly: np.ndarray, lx: np.ndarray,
                      kernel: int, fullness: float, around: bool = True) -> None:
        """Recomputes the field of every cell within ``kernel`` of window cells (k, ly, lx)
        (``around=False``: of those cells only).

        The window must keep 2 kernel + 1 cells between these cells and its border."""
        if len(k) == 0:
            return
        kr = int(kernel)
        W = win.W
        size = len(win.which) * W * W

        def offsets(r):
            o = np.arange(-r, r + 1)
            return (o[:, None] * W + o[None, :]).reshape(-1)
        base = (k * W + ly) * W + lx
        # windows of long beams (80 m: 3000+ cells a side, for many particles) are too
        # big for dense scratch arrays: sorted keys there
        sparse = size > _SCRATCH_CELLS

        def unique(a):
            return np.unique(a) if sparse else self._unique(a, size)
        if around:
            ring1 = unique((base[:, None] + offsets(kr)).reshape(-1))
            ring2 = unique((base[:, None] + offsets(2 * kr)).reshape(-1))
        else:
            ring1 = unique(base)
            ring2 = unique((ring1[:, None] + offsets(kr)).reshape(-1))
        # mean hit point of every occupied cell the refreshed cells look at, EMPTY elsewhere
        k2, rem = np.divmod(ring2, W * W)
        y2, x2 = np.divmod(rem, W)
        f2 = win.flat(k2, y2, x2)
        h = self.hits.reshape(-1)[f2]
        occ = (h > 0) & (h > fullness * self.visits.reshape(-1)[f2])
        vals = np.where(occ, self.mean.reshape(-1)[f2], EMPTY).astype(np.complex64)
        if sparse:
            near = vals
        else:
            if len(self._cscratch) < size:
                self._cscratch = np.zeros(size, np.complex64)
            near = self._cscratch
            near[ring2] = vals
        k1, rem = np.divmod(ring1, W * W)
        y1, x1 = np.divmod(rem, W)
        self._own_window(win, win.tile_key(k1, y1, x1))
        centre = ((win.x0[k1] + x1 + 0.5) + 1j * (win.y0[k1] + y1 + 0.5)).astype(np.complex64)
        best = np.full(len(ring1), np.inf, np.float32)
        out = np.full(len(ring1), EMPTY, np.complex64)
        for o in offsets(kr):
            # ring2 holds ring1 + o (it is ring1 grown by kernel), sorted when sparse
            m = np.take(near, np.searchsorted(ring2, ring1 + o) if sparse else ring1 + o)
            e = m - centre
            d2 = e.real * e.real + e.imag * e.imag
            better = d2 < best
            best = np.where(better, d2, best)
            out = np.where(better, m, out)
        self.field.reshape(-1)[win.flat(k1, y1, x1)] = out

    # ----------------------------------------------------------- reading
    def dense(self, p: int) -> Tuple[np.ndarray, np.ndarray]:
        """Particle ``p``'s whole grid as dense (hits, visits) arrays, shape ``self.shape``."""
        t = self.tables[int(p)]
        th, tw = t.shape

        def unfold(a):
            return a[t].transpose(0, 2, 1, 3).reshape(th * TILE, tw * TILE)
        return unfold(self.hits), unfold(self.visits)

    def known_dense(self, p: int) -> Tuple[np.ndarray, np.ndarray, Tuple[float, float]]:
        """Particle ``p``'s grid over its known area only (the bounding box of the tiles
        it has written): (hits, visits, origin (x, y) m of the box's lower-left corner).

        The map gmapping publishes grows with the area seen; this keeps /map (and its
        cost) to that size instead of the tables' whole extent (+-100 m by default)."""
        t = self.tables[int(p)]
        rows = np.flatnonzero(t.any(axis=1))
        cols = np.flatnonzero(t.any(axis=0))
        if len(rows) == 0:
            rows = cols = np.zeros(1, np.int64)
        t = t[rows[0]:rows[-1] + 1, cols[0]:cols[-1] + 1]
        th, tw = t.shape

        def unfold(a):
            return a[t].transpose(0, 2, 1, 3).reshape(th * TILE, tw * TILE)
        ox, oy = self.origin
        origin = (ox + int(cols[0]) * TILE * self.delta, oy + int(rows[0]) * TILE * self.delta)
        return unfold(self.hits), unfold(self.visits), origin

    def dense_mean(self, p: int) -> np.ndarray:
        """Particle ``p``'s mean hit points (complex, grid cells) as a dense array."""
        t = self.tables[int(p)]
        th, tw = t.shape
        return self.mean[t].transpose(0, 2, 1, 3).reshape(th * TILE, tw * TILE)
