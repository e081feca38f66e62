"""The module-grid stage: the far markers, a few pixels per module, blurred.

zbar samples one pixel per module and loses them; knowing what every QR symbol looks
like (its function patterns) the symbol's module grid is fitted to the image
(:func:`fit_module_grid`: version, orientation and a homography, Gauss-Newton on the
grey levels), each module is read as the reflectance that best explains the pixels
over it (:func:`read_modules`), and a clean synthetic symbol (:func:`module_image`) goes
to a decoder, whose Reed-Solomon decoding still checks every read (a wrong read
decodes nothing rather than something wrong).
"""
import functools
import math
from dataclasses import dataclass
from typing import Optional, Sequence, Tuple

import numpy as np
from scipy import sparse  # imported with the module: its first import costs ~0.2 s
from scipy.sparse.linalg import splu

__all__ = ['GRID_VERSIONS', 'ModuleGrid', 'qr_function_patterns', 'fit_module_grid',
           'read_modules', 'refit_module_grid', 'module_image']

GRID_VERSIONS = (1, 2, 3, 4)   # QR versions the grid stage tries (21 to 33 modules)
_GRID_PPM = 6                  # px per module of the function-pattern template
_GRID_MARGIN = 2               # modules around the symbol in the template (border + unknown)
_GRID_FIT_PPM = 2.0            # px per module of the rectified region the fit runs on
_GRID_MAX_ERROR = 0.15         # function-pattern modules read wrong: above it, no grid
_GRID_BLUR = 0.5               # template blur (Gaussian sigma, modules)
_GRID_SHARP = 3.0              # px per module from which a module is read at its centre
_GRID_ITERATIONS = 6           # Gauss-Newton steps of the grid fit, at most
last_correlation = None        # the last fit's best function-pattern correlation (-1..1)
_GRID_STEP_TOL = 1e-3          # ... until no parameter moves more than this (normalised)
_GRID_COARSE_STEP = 3          # the first steps on one pixel in this many (regions of 4096+ px)
_GRID_COARSE_TOL = 3e-3        # ... until no parameter moves more than this
_GRID_FINE_ITERATIONS = 2      # then at most this many steps on every pixel
# the outline's least elongation (its minimum-area rectangle's short side over its long
# one): a square seen 80 deg off its normal is 0.17; the grids decoded on the foreign
# frames (seeds 1, 3, 5) had 0.26-1, a dark line's hull on an empty frame 0.08-0.10
_GRID_MIN_ASPECT = 0.15


def qr_function_patterns(version: int) -> Tuple[np.ndarray, np.ndarray]:
    """The modules that every QR symbol of ``version`` (1-6) has whatever it encodes, as
    two n x n boolean matrices (n = 17 + 4 version, row-major from the top-left):
    ``dark`` and ``known``. Known: the three finder patterns with their light separators,
    the two timing patterns, the dark module and, from version 2, the alignment pattern
    (ISO/IEC 18004); the format and data modules are unknown."""
    if not 1 <= int(version) <= 6:
        raise ValueError('QR version 1-6 expected, got %r' % version)
    return _function_patterns(int(version))


@functools.lru_cache(maxsize=8)
def _function_patterns(version: int) -> Tuple[np.ndarray, np.ndarray]:
    """:func:`qr_function_patterns`, cached (the arrays are read-only)."""
    n = 17 + 4 * version
    dark = np.zeros((n, n), bool)
    known = np.zeros((n, n), bool)
    r, c = np.mgrid[-1:8, -1:8]
    ring = np.maximum(abs(r - 3), abs(c - 3))
    finder = (ring <= 1) | (ring == 3)
    for r0, c0 in ((0, 0), (0, n - 7), (n - 7, 0)):
        rr, cc = r + r0, c + c0
        ok = (rr >= 0) & (rr < n) & (cc >= 0) & (cc < n)
        known[rr[ok], cc[ok]] = True
        dark[rr[ok], cc[ok]] = finder[ok]
    k = np.arange(8, n - 8)
    known[6, k] = known[k, 6] = True
    dark[6, k] = dark[k, 6] = k % 2 == 0
    known[n - 8, 8] = dark[n - 8, 8] = True
    if version >= 2:
        a = n - 7
        r, c = np.mgrid[-2:3, -2:3]
        known[a + r, a + c] = True
        dark[a + r, a + c] = np.maximum(abs(r), abs(c)) != 1
    dark.flags.writeable = known.flags.writeable = False
    return dark, known


@dataclass
class ModuleGrid:
    """A QR symbol's module grid fitted in a grey image.

    ``homography`` maps image pixels to module coordinates: module (row r, column c)
    covers [c, c + 1) x [r, r + 1), the symbol [0, n) x [0, n). ``function_error`` is
    the fraction of its function-pattern modules read wrong through it (0: a perfect fit)."""
    version: int
    homography: np.ndarray
    function_error: float

    @property
    def size(self) -> int:
        """Modules per side (n)."""
        return 17 + 4 * self.version

    def to_image(self, uv: np.ndarray) -> np.ndarray:
        """Image pixels (N x 2) of module coordinates ``uv`` (N x 2)."""
        import cv2
        inv = np.linalg.inv(self.homography)
        return cv2.perspectiveTransform(np.asarray(uv, np.float64).reshape(-1, 1, 2),
                                        inv).reshape(-1, 2)

    def pixels_per_module(self) -> float:
        """Mean side of a module in the image (px)."""
        import cv2
        n = self.size
        q = self.to_image(np.float64([[0, 0], [n, 0], [n, n], [0, n]])).astype(np.float32)
        return math.sqrt(abs(cv2.contourArea(q))) / n


_templates = {}


def _grid_template(version: int):
    """The function-pattern template of ``version`` (cached): see :func:`_template`."""
    if version not in _templates:
        _templates[version] = _template(*qr_function_patterns(version))
    return _templates[version]


def _template(dark: np.ndarray, known: np.ndarray):
    """The template of a symbol whose ``known`` modules are ``dark`` or light, at
    _GRID_PPM px per module (light 1, dark 0, unknown 0.5, blurred by _GRID_BLUR
    modules, inside its light border and a margin), its mask of known pixels, the two
    at _GRID_FIT_PPM px per module (the mask boolean), and the template's x and y
    gradients."""
    import cv2
    n, m = dark.shape[0], _GRID_MARGIN
    img = np.full((n + 2 * m, n + 2 * m), 0.5, np.float32)
    msk = np.zeros(img.shape, np.uint8)
    img[m - 1:m + n + 1, m - 1:m + n + 1] = 1.0          # the light border
    msk[m - 1:m + n + 1, m - 1:m + n + 1] = 1
    img[m:m + n, m:m + n] = np.where(known, np.where(dark, 0.0, 1.0), 0.5)
    msk[m:m + n, m:m + n] = known
    one = np.ones((_GRID_PPM, _GRID_PPM), np.float32)
    img = cv2.GaussianBlur(np.kron(img, one), (0, 0), _GRID_BLUR * _GRID_PPM)
    msk = np.kron(msk, one.astype(np.uint8))
    side = int(round(img.shape[0] * _GRID_FIT_PPM / _GRID_PPM))
    small = cv2.resize(img, (side, side), interpolation=cv2.INTER_AREA)
    small_mask = cv2.resize(msk, (side, side), interpolation=cv2.INTER_NEAREST) > 0
    gy, gx = np.gradient(img)
    return img, msk, small, small_mask, gx.astype(np.float32), gy.astype(np.float32)


@functools.lru_cache(maxsize=8)
def _correlation_template(version: int):
    """The small template of ``version``, its known pixels less their mean, of unit norm
    (the vector the version and orientation search correlates with), and for each of
    the 4 rotations k the flat indices of the warped crop's pixels that np.rot90(warped,
    k)[mask] takes (4 x K): the 4 orientations' samples in one gather."""
    small, small_mask = _grid_template(version)[2:4]
    t = small[small_mask] - small[small_mask].mean()
    flat = np.arange(small.size).reshape(small.shape)
    turns = np.stack([np.rot90(flat, k)[small_mask] for k in range(4)])
    return small, t / np.linalg.norm(t), turns


def _module_to_template(version: int) -> np.ndarray:
    """3 x 3: module coordinates -> template pixels (pixel centres on integers)."""
    s, m = float(_GRID_PPM), _GRID_MARGIN
    return np.array([[s, 0, s * m - 0.5], [0, s, s * m - 0.5], [0, 0, 1]])


def _centre_samples(g: np.ndarray, grid: ModuleGrid) -> np.ndarray:
    """The grey level (bilinear) at every module's centre, n x n."""
    import cv2
    n = grid.size
    r, c = np.mgrid[0:n, 0:n]
    xy = grid.to_image(np.stack([c + 0.5, r + 0.5], -1).reshape(-1, 2))
    return _sample(g, xy[:, 0], xy[:, 1], cv2.INTER_LINEAR).reshape(n, n)


def _function_error(g: np.ndarray, grid: ModuleGrid) -> float:
    """Fraction of the function-pattern modules that the centre samples read wrong."""
    dark, known = qr_function_patterns(grid.version)
    return float(np.mean(_centre_dark(g, grid, dark, known)[known] != dark[known]))


def _unit_grey(grey: np.ndarray) -> np.ndarray:
    """``grey`` as float32 stretched to 0 (its darkest) .. 1 (its lightest): the scale the
    grid templates use."""
    g = grey.astype(np.float32)
    return (g - g.min()) / max(1.0, float(g.max() - g.min()))


def _sample(img: np.ndarray, x: np.ndarray, y: np.ndarray, interpolation: int,
            border: Optional[int] = None) -> np.ndarray:
    """``img`` at the points (x, y) (pixels, any number of them: cv2.remap takes maps of
    under 32767 columns, so they are folded into rows): N values, N x channels for a
    multi-channel ``img``; off the image the nearest edge pixel (``border`` None) or 0
    (``cv2.BORDER_CONSTANT``)."""
    import cv2
    n = x.size
    if n == 0:      # cv2.remap asserts on an empty map (!_map1.empty()): nothing to sample
        return np.zeros(0, img.dtype)
    cols = 1024
    rows = -(-n // cols)
    mx = np.zeros(rows * cols, np.float32)
    my = np.zeros(rows * cols, np.float32)
    mx[:n], my[:n] = x.ravel(), y.ravel()
    out = cv2.remap(img, mx.reshape(rows, cols), my.reshape(rows, cols), interpolation,
                    borderMode=cv2.BORDER_REPLICATE if border is None else border,
                    borderValue=0)
    return out.ravel()[:n] if out.ndim == 2 else out.reshape(rows * cols, -1)[:n]


def _refine_homography(g: np.ndarray, h_ct: np.ndarray, template, damping: float = 1e-3,
                       iterations: int = _GRID_ITERATIONS) -> Optional[np.ndarray]:
    """``h_ct`` (3 x 3, image -> template pixels) refined so that the template's known
    modules, scaled and offset in grey level, best match the image ``g`` (least
    squares, Gauss-Newton with Levenberg damping); None when it degenerates.

    The correction is a homography of normalised template coordinates (centre 0, half
    side 1), so that its eight parameters have like scales."""
    import cv2
    img, msk, _, _, gx, gy = template
    side = img.shape[0]
    c, s = 0.5 * (side - 1), 0.5 * side
    norm = np.array([[1 / s, 0, -c / s], [0, 1 / s, -c / s], [0, 0, 1]])
    # the image pixels that start on the template's known area or near it
    if not np.isfinite(h_ct).all() or abs(np.linalg.det(h_ct)) < 1e-12:
        return None
    inv = np.linalg.inv(h_ct)
    box = cv2.perspectiveTransform(np.float64([[0, 0], [side, 0], [side, side], [0, side]])
                                   .reshape(-1, 1, 2), inv).reshape(-1, 2)
    x0, y0 = np.maximum(np.floor(box.min(0)).astype(int), 0)
    x1 = min(int(np.ceil(box[:, 0].max())), g.shape[1] - 1)
    y1 = min(int(np.ceil(box[:, 1].max())), g.shape[0] - 1)
    if x1 - x0 < 4 or y1 - y0 < 4:
        return None
    ys, xs = np.mgrid[y0:y1 + 1, x0:x1 + 1]
    pts = np.stack([xs.ravel(), ys.ravel()], -1).astype(np.float64)
    xn = cv2.perspectiveTransform(pts.reshape(-1, 1, 2), norm @ h_ct).reshape(-1, 2)
    y = g[ys, xs].ravel().astype(np.float64)
    delta = np.eye(3)
    gain = np.array([0.0, 1.0])              # grey = gain[0] + gain[1] * template
    levels = cv2.merge([img, gx, gy])
    # coarse to fine: the first steps on a subset of the pixels (one in _GRID_COARSE_STEP),
    # to a looser tolerance, then the last ones on all of them
    coarse = slice(None, None, _GRID_COARSE_STEP) if xn.shape[0] >= 4096 else slice(None)
    for sel, n_iter, tol in ((coarse, iterations, _GRID_COARSE_TOL),
                             (slice(None), _GRID_FINE_ITERATIONS, _GRID_STEP_TOL)):
        got = _gauss_newton(xn[sel], y[sel], delta, gain, template, levels, s, c, damping,
                            n_iter, tol)
        if got is None:
            return None
        delta, gain = got
    return np.linalg.inv(norm) @ delta @ norm @ h_ct


def _gauss_newton(xn, y, delta, gain, template, levels, s, c, damping, iterations, tol):
    """Up to ``iterations`` damped Gauss-Newton steps of :func:`_refine_homography` on
    the pixels ``xn`` (normalised template coordinates at the start, N x 2) of grey
    levels ``y``, from ``delta`` and ``gain``, until no parameter moves more than
    ``tol``; (delta, gain), or None when the fit degenerates. ``levels``: the template
    and its x and y gradients as one 3-channel image."""
    import cv2
    msk = template[1]
    x1 = np.empty((xn.shape[0], 3))     # (x, y, 1) per point
    x1[:, :2], x1[:, 2] = xn, 1.0
    delta = delta.copy()
    for _ in range(iterations):
        xh = x1 @ delta.T                # delta[2, 2] stays 1: xh[:, 2] is the denominator
        den = xh[:, 2]
        u, v = xh[:, 0] / den, xh[:, 1] / den
        mu, mv = s * u + c, s * v + c
        # the known modules: the mask's outer margin (a module wide) is 0, so a point
        # off the template (the constant border) or on its edge is never known
        sel = np.flatnonzero(_sample(msk, mu, mv, cv2.INTER_NEAREST, cv2.BORDER_CONSTANT))
        if sel.size < 32:
            return None
        # the template and its two gradients in one remap
        tg = _sample(levels, mu[sel], mv[sel], cv2.INTER_LINEAR).reshape(-1, 3).astype(np.float64)
        t = tg[:, 0]
        xa = x1[sel]
        b = gain[1]
        w = (b * s) / den[sel]
        pu, pv = w * tg[:, 1], w * tg[:, 2]                     # d grey / d u, d v
        q = -(pu * u[sel] + pv * v[sel])
        jac = np.empty((t.size, 10))
        np.multiply(pu[:, None], xa, out=jac[:, 0:3])
        np.multiply(pv[:, None], xa, out=jac[:, 3:6])
        np.multiply(q[:, None], xa[:, :2], out=jac[:, 6:8])
        jac[:, 8], jac[:, 9] = 1.0, t
        r = gain[0] + b * t - y[sel]
        jtj = jac.T @ jac
        jtj.flat[::11] *= 1.0 + damping
        jtj.flat[::11] += 1e-9
        ok, step = cv2.solve(jtj, -(r @ jac), flags=cv2.DECOMP_CHOLESKY)
        if not ok:
            return None
        step = step.ravel()
        delta.flat[:8] += step[:8]      # row-major: the first 8 entries, [2, 2] stays 1
        gain = gain + step[8:]
        if not np.isfinite(step).all() or gain[1] <= 0:
            return None
        if np.abs(step[:8]).max() < tol:
            break
    return delta, gain


def _best_outline(g, shrink, start, v, quad_img, turns, given, best):
    """``best`` (score, version, outline) or, when better, the correlation of the
    version ``v`` template with the crop ``g`` rectified through ``quad_img`` read from
    each of its first ``turns`` corners."""
    import cv2
    small, t, rotations = _correlation_template(v)
    warped = cv2.warpPerspective(g, shrink @ start(quad_img, v, given), small.shape[::-1],
                                 flags=cv2.INTER_LINEAR, borderValue=0.5)
    rect = warped.ravel()[rotations[:turns]].astype(np.float64)     # turns x K
    # t has zero mean: the samples' own mean drops out of rect @ t, and their spread is
    # sum(x^2) - (sum x)^2 / K (in float64: no cancellation on a nearly uniform crop)
    total = rect.sum(axis=1)
    spread = np.einsum('ij,ij->i', rect, rect) - total * total / rect.shape[1]
    scores = (rect @ t) / np.sqrt(np.maximum(1e-18, spread))
    rot = int(np.argmax(scores))
    if best is None or scores[rot] > best[0]:
        return float(scores[rot]), v, np.roll(quad_img, -rot, axis=0)
    return best


def fit_module_grid(grey: np.ndarray, quad: np.ndarray, paper: bool = True,
                    versions: Sequence[int] = GRID_VERSIONS,
                    min_correlation: float = -1.0) -> Optional[ModuleGrid]:
    """The module grid of the QR symbol outlined by ``quad`` (4 x 2, clockwise from
    top-left) in the grey image ``grey``, or None when no version fits.

    ``paper``: the quad is the marker's light paper (the symbol plus a one-module
    border) rather than the symbol's dark modules. The version and the orientation are
    the ones whose function patterns correlate best with the image; the homography is
    then refined on the known modules (:func:`_refine_homography`), trying the other
    outline reading when the first leaves function-pattern modules wrong."""
    import cv2
    q = np.asarray(quad, np.float32).reshape(4, 2)
    if not np.isfinite(q).all() or abs(cv2.contourArea(q)) < 64.0:
        return None     # not a quadrilateral a symbol could be read in (8 x 8 px at least)
    width, height = cv2.minAreaRect(q)[1]
    if min(width, height) < _GRID_MIN_ASPECT * max(width, height):
        return None     # a line or an edge, not a square seen from within ~80 deg
    # a large symbol is fitted on a smaller copy (the fit needs ~3 px per module; the
    # quad spans at least 23 modules, a version 1 symbol and its border)
    f = min(1.0, _GRID_SHARP * 23 / max(1.0, math.sqrt(abs(cv2.contourArea(q)))))
    if f < 0.75:
        small_grey = cv2.resize(grey, None, fx=f, fy=f, interpolation=cv2.INTER_AREA)
        fx, fy = small_grey.shape[1] / grey.shape[1], small_grey.shape[0] / grey.shape[0]
        to_small = np.array([[fx, 0, 0.5 * fx - 0.5], [0, fy, 0.5 * fy - 0.5], [0, 0, 1]])
        q_small = cv2.perspectiveTransform(q.reshape(-1, 1, 2), to_small).reshape(4, 2)
        grid = fit_module_grid(small_grey, q_small, paper, versions, min_correlation)
        if grid is not None:
            grid.homography = grid.homography @ to_small
        return grid
    g = _unit_grey(grey)
    k = _GRID_FIT_PPM / _GRID_PPM
    shrink = np.array([[k, 0, 0.5 * k - 0.5], [0, k, 0.5 * k - 0.5], [0, 0, 1]])

    def start(corners_img, v, span):
        """crop -> template pixels, ``corners_img`` read as the outline ``span`` modules
        out of the symbol of version ``v``."""
        n = 17 + 4 * v
        lo, hi = -span, n + span
        corners = np.float32([[lo, lo, 1], [hi, lo, 1], [hi, hi, 1], [lo, hi, 1]])
        corners = (corners @ _module_to_template(v).T)[:, :2].astype(np.float32)
        return cv2.getPerspectiveTransform(corners_img, corners)

    # the symbol's corner without a finder pattern is the one the quad may miss: the
    # dark modules' hull need not reach it (then it is completed as a parallelogram).
    # Outline (quad, rotations): the quad read from each of its 4 corners is one warp
    # rotated by 90 deg steps (np.rot90: corner k at the top-left), so 4 orientations
    # cost one warp a version
    completed = []
    if not paper:
        for rot in range(4):
            r = np.roll(q, rot, axis=0)
            completed.append(np.float32([r[0], r[1], r[1] + r[3] - r[0], r[3]]))
    # version and orientation: the best correlation on the known modules, the crop
    # rectified onto the small template; the completed outlines only for the version
    # the quad itself correlates best with (a cluttered region's dark hull costs 8
    # warps, not 20)
    given = 1 if paper else 0
    best = None
    for v in versions:
        best = _best_outline(g, shrink, start, v, q, 4, given, best)
    if completed:
        for quad_img in completed:
            best = _best_outline(g, shrink, start, best[1], quad_img, 1, given, best)
    global last_correlation
    last_correlation = None if best is None else best[0]
    if best is None or best[0] < min_correlation:
        return None     # no symbol's function patterns there: not worth the refinement
    _, v, corners_img = best
    template = _grid_template(v)
    t_to_m = np.linalg.inv(_module_to_template(v))
    found = None
    for span in (given, 1 - given):     # the outline as given, then the other reading
        h_ct = _refine_homography(g, start(corners_img, v, span), template)
        if h_ct is None:
            continue
        grid = ModuleGrid(v, t_to_m @ h_ct, 1.0)
        try:
            grid.function_error = _function_error(g, grid)
        except (np.linalg.LinAlgError, cv2.error):
            continue
        if found is None or grid.function_error < found.function_error:
            found = grid
        # a close fit needs no other reading; nor does one far off: the other reading
        # (an outline one module further in or out) never turned a fit with more than
        # _GRID_MAX_ERROR of its function-pattern modules wrong into a grid (foreign
        # frames seeds 1, 3, 5: 0 of 24; each such try cost a refinement, ~1.3 ms)
        if found.function_error <= 0.02 or found.function_error > _GRID_MAX_ERROR:
            break
    if found is None or found.function_error > _GRID_MAX_ERROR:
        return None
    return found


def read_modules(grey: np.ndarray, grid: ModuleGrid, footprint: float = 1.5,
                 subsamples: int = 3, prior: float = 0.05) -> np.ndarray:
    """The symbol's modules (n x n bool, True = dark) read from ``grey`` through ``grid``.

    Modules of more than a few pixels are read at their centre. Smaller ones are
    estimated together: each pixel is modelled as the mean reflectance over its
    footprint (``footprint`` px square, the renderer's texture filtering) of the modules
    under it, and the unknown modules' reflectances are the regularised least-squares
    solution (``prior`` pulls them to grey), so that a pixel straddling two modules
    still tells them apart. The function patterns are returned as they must be."""
    dark_fp, known = qr_function_patterns(grid.version)
    n = grid.size
    g = _unit_grey(grey)
    if grid.pixels_per_module() >= _GRID_SHARP:
        return _centre_read(g, grid)
    # the pixels over the paper (the symbol and its one-module light border)
    outline = grid.to_image(np.float64([[-1, -1], [n + 1, -1], [n + 1, n + 1], [-1, n + 1]]))
    x0, y0 = np.maximum(np.floor(outline.min(0)).astype(int), 0)
    x1 = min(int(np.ceil(outline[:, 0].max())), g.shape[1] - 1)
    y1 = min(int(np.ceil(outline[:, 1].max())), g.shape[0] - 1)
    k2 = subsamples * subsamples
    off = ((np.arange(subsamples) + 0.5) / subsamples - 0.5) * footprint
    ox, oy = (o.ravel() for o in np.meshgrid(off, off))
    xs = np.arange(x0, x1 + 1, dtype=np.float64)[None, :]
    ys = np.arange(y0, y1 + 1, dtype=np.float64)[:, None]
    hm = grid.homography

    def row(k):
        """Row ``k`` of the homography at every subsample (pixels x subsamples): its
        value at the pixel plus the subsample's offset (it is affine in x, y)."""
        return ((hm[k, 0] * xs + hm[k, 1] * ys + hm[k, 2]).reshape(-1, 1)
                + (hm[k, 0] * ox + hm[k, 1] * oy)[None, :])
    w = row(2)
    u = np.floor(row(0) / w).astype(np.intp)
    v = np.floor(row(1) / w).astype(np.intp)
    # only the pixels whose whole footprint is on the paper
    whole = ((u >= -1) & (u <= n) & (v >= -1) & (v <= n)).all(axis=1)
    u, v, y = u[whole], v[whole], g[y0:y1 + 1, x0:x1 + 1].ravel()[whole]
    symbol = (u >= 0) & (u < n) & (v >= 0) & (v < n)
    flat = np.where(symbol, v * n + u, n * n)              # n * n: the light border
    fixed = np.append(known.ravel(), True)
    reflectance = np.append(np.where(dark_fp, 0.0, 1.0).ravel(), 1.0)
    unknown = np.full(n * n + 1, -1)
    unknown[~fixed] = np.arange(int((~fixed).sum()))
    nd = int((~fixed).sum())
    col = unknown[flat]                                    # -1: a known module
    predicted = np.where(col < 0, reflectance[flat], 0.0).sum(axis=1) / k2
    pure = (col < 0).all(axis=1)                           # pixels over known modules only
    if pure.sum() < 8:
        return _centre_read(g, grid)
    gain = np.linalg.lstsq(np.stack([np.ones(pure.sum()), predicted[pure]], 1), y[pure],
                           rcond=None)[0]                  # grey = a + b reflectance
    if gain[1] <= 1e-3:
        return _centre_read(g, grid)
    # normal equations of the weights matrix (pixels x unknown modules, the share of
    # each pixel's subsamples on each module): sparse, a few modules a pixel, so they
    # are built and solved sparse (a dense Cholesky of a version 4's ~850 unknowns cost
    # 10-70 ms a read, bench/bench_qr_foreign.py; this one ~1 ms)
    rows = ~pure
    c = col[rows]
    on = c >= 0
    pixel = np.broadcast_to(np.arange(c.shape[0])[:, None], c.shape)[on]
    weights = sparse.csr_matrix((np.full(pixel.size, 1.0 / k2), (pixel, c[on])),
                                shape=(c.shape[0], nd))      # duplicates are summed
    lhs = (weights.T @ weights + prior * sparse.identity(nd, format='csr')).tocsc()
    resid = ((y - gain[0]) / gain[1] - predicted)[rows]
    rhs = weights.T @ resid
    try:
        # symmetric positive definite: SuperLU in symmetric mode, no pivoting, in the
        # modules' own row-major order (already banded: 0.45 ms a system against 0.63
        # with a minimum-degree order and 0.81 for spsolve's default, 29 recorded reads)
        solution = splu(lhs, permc_spec='NATURAL', diag_pivot_thresh=0.0,
                        options=dict(SymmetricMode=True)).solve(rhs + prior * 0.5)
    except RuntimeError:        # a singular system (cannot be with prior > 0, but guarded)
        return _centre_read(g, grid)
    if not np.all(np.isfinite(solution)):
        return _centre_read(g, grid)
    reflectance[~fixed] = solution
    return np.where(known, dark_fp, reflectance[:-1].reshape(n, n) < 0.5)


def _centre_read(g: np.ndarray, grid: ModuleGrid) -> np.ndarray:
    """Modules read at their centres, thresholded halfway between the function
    patterns' dark and light levels; the function patterns as they must be."""
    dark_fp, known = qr_function_patterns(grid.version)
    return np.where(known, dark_fp, _centre_dark(g, grid, dark_fp, known))


def _centre_dark(g, grid, dark_fp, known) -> np.ndarray:
    """n x n: True where the module's centre is darker than halfway between the function
    patterns' dark and light levels."""
    v = _centre_samples(g, grid)
    return v < 0.5 * (v[known & dark_fp].mean() + v[known & ~dark_fp].mean())


def refit_module_grid(grey: np.ndarray, grid: ModuleGrid, dark: np.ndarray) -> ModuleGrid:
    """``grid`` refined on every module of the symbol read through it (``dark``, n x n),
    not only its function patterns: twice the pixels for the fit, for a second reading
    when the first did not decode. ``grid`` itself when the refinement degenerates."""
    g = _unit_grey(grey)
    to_t = _module_to_template(grid.version)
    h_ct = _refine_homography(g, to_t @ grid.homography,
                              _template(dark, np.ones_like(dark, dtype=bool)))
    if h_ct is None:
        return grid
    out = ModuleGrid(grid.version, np.linalg.inv(to_t) @ h_ct, 1.0)
    out.function_error = _function_error(g, out)
    return out if out.function_error <= grid.function_error + 0.01 else grid


def module_image(dark: np.ndarray, pixels_per_module: int = 6, quiet: int = 4) -> np.ndarray:
    """A clean image (uint8, 0 dark, 255 light) of the module matrix ``dark`` with a
    ``quiet``-module light zone around it, for zbar."""
    n = dark.shape[0]
    img = np.full((n + 2 * quiet, n + 2 * quiet), 255, np.uint8)
    img[quiet:quiet + n, quiet:quiet + n] = np.where(dark, 0, 255)
    return np.kron(img, np.ones((pixels_per_module, pixels_per_module), np.uint8))
