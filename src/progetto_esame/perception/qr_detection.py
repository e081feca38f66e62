"""QR marker detection: an image array in, the decoded symbols out (the report's OpenCV node).

The report's pipeline is: grey-scale, binarise with the fixed threshold 50, scan the
binary image with zbar, publish every symbol found. :class:`QRDetector` keeps that
as its first stage and makes it cheap and longer-ranged:

* **regions of interest**: after the threshold only the dark pixels (<= 50) can be
  QR modules; :func:`candidate_regions` groups them on a coarse grid and zbar scans
  those crops instead of the whole 1280x720 frame: the same symbols for ~2 ms a frame
  instead of ~10-20 ms. A frame whose dark pixels cover too much of it is scanned
  whole, as in the report.
* **fallback stages**, tried on a region only when the previous ones decoded
  nothing in it. ``grid`` (the default's second stage) is for the far markers, whose
  modules are 1.3-3 pixels wide and blurred by the renderer's texture filtering, where
  zbar's one-sample-per-module reading fails: it fits the symbol's module grid to the
  function patterns every QR symbol has (:func:`fit_module_grid`: version, orientation
  and a homography, Gauss-Newton on the grey levels), reads the modules together by
  least squares over the pixels' footprints (:func:`read_modules`), refits on the
  whole symbol read if that does not decode, and hands zbar a clean synthetic symbol
  (:func:`module_image`): zbar's Reed-Solomon decoding still checks every read.
  ``rectified`` warps the marker's quadrilateral to a fronto-parallel square and
  binarises it with Otsu's threshold; ``upscaled`` hands zbar the grey region enlarged
  2x; ``grey`` the raw grey region (zbar's own binarisation). On the simulator's frames
  the report's stage alone decodes reliably to ~1 m (0-45 deg off the marker's normal);
  with ``grid`` (the default) from 0.5 m to 3.5-4 m head-on and 2.5-3 m at 45 deg.

The stage names are the values of the node's ``~stages`` parameter; the benchmark
``bench/bench_qr.py`` measures what each one buys. Nothing here imports rospy.
"""
import functools
import math
from dataclasses import dataclass
from typing import List, Optional, Sequence, Tuple

import numpy as np

__all__ = ['REPORT_THRESHOLD', 'STAGES', 'DEFAULT_STAGES', 'SUPPORTED_ENCODINGS',
           'ImageFormatError', 'Symbol', 'QRDetector', 'bytes_per_pixel', 'grey_image', 'binarize',
           'candidate_regions', 'marker_quad', 'rectify', 'zbar_decode', 'GRID_VERSIONS',
           'ModuleGrid', 'qr_function_patterns', 'fit_module_grid', 'read_modules',
           'refit_module_grid', 'module_image', 'viewing_pose', 'robot_fits', 'markers_in_view']

REPORT_THRESHOLD = 50
STAGES = ('binary', 'grid', 'rectified', 'grey', 'upscaled')
# the node's default: the report's stage, then the module grid (bench/bench_qr.py: the
# rectified and upscaled stages after it decode no frame more)
DEFAULT_STAGES = ('binary', 'grid')
# the sensor_msgs encodings the detector takes, and their bytes per pixel
SUPPORTED_ENCODINGS = {'rgb8': 3, 'bgr8': 3, 'rgba8': 4, 'bgra8': 4, 'mono8': 1}


class ImageFormatError(ValueError):
    """An image the detector cannot use: unsupported encoding, empty, wrong shape or type."""


@dataclass(frozen=True)
class Symbol:
    """One decoded QR symbol: its text, its outline in the frame (pixels) and the stage
    that decoded it."""
    data: str
    polygon: Tuple[Tuple[int, int], ...]
    stage: str

    @property
    def centre(self) -> Tuple[float, float]:
        """Mean of the outline's corners (pixels)."""
        p = np.asarray(self.polygon, dtype=float).reshape(-1, 2)
        return float(p[:, 0].mean()), float(p[:, 1].mean())


def bytes_per_pixel(encoding: str) -> int:
    """Bytes per pixel of a supported sensor_msgs ``encoding``; :class:`ImageFormatError`
    naming the supported ones for any other."""
    if encoding not in SUPPORTED_ENCODINGS:
        raise ImageFormatError('unsupported encoding %r (supported: %s)'
                               % (encoding, ', '.join(SUPPORTED_ENCODINGS)))
    return SUPPORTED_ENCODINGS[encoding]


def grey_image(image: np.ndarray, encoding: str = 'rgb8') -> np.ndarray:
    """The 8-bit grey image of ``image`` given in a sensor_msgs encoding.

    rgb8 (the camera's), bgr8, rgba8, bgra8 and mono8 are converted with OpenCV's
    weights; anything else, an empty image or a shape that does not match the
    encoding raises :class:`ImageFormatError` (the caller logs it and goes on)."""
    import cv2
    n = bytes_per_pixel(encoding)
    a = np.asarray(image)
    if a.dtype != np.uint8:
        raise ImageFormatError('%s image of type %s, expected uint8' % (encoding, a.dtype))
    if a.ndim == 3 and a.shape[2] == 1:
        a = a[:, :, 0]
    if (n == 1 and a.ndim != 2) or (n > 1 and (a.ndim != 3 or a.shape[2] != n)):
        raise ImageFormatError('%s image of shape %s, expected (H, W%s)'
                               % (encoding, a.shape, '' if n == 1 else ', %d' % n))
    if a.shape[0] == 0 or a.shape[1] == 0:
        raise ImageFormatError('empty %s image (%d x %d)' % (encoding, a.shape[1], a.shape[0]))
    if n == 1:
        return a
    code = {'rgb8': cv2.COLOR_RGB2GRAY, 'bgr8': cv2.COLOR_BGR2GRAY,
            'rgba8': cv2.COLOR_RGBA2GRAY, 'bgra8': cv2.COLOR_BGRA2GRAY}[encoding]
    return cv2.cvtColor(a, code)


def binarize(grey: np.ndarray, threshold: int = REPORT_THRESHOLD) -> np.ndarray:
    """The report's binary image: 255 where grey > ``threshold``, else 0."""
    import cv2
    return cv2.threshold(grey, threshold, 255, cv2.THRESH_BINARY)[1]


def zbar_decode(image: np.ndarray) -> list:
    """zbar's QR symbols in a grey or binary image (pyzbar ``Decoded`` records);
    the other symbologies are disabled (faster, and no false 1D barcodes)."""
    from pyzbar import pyzbar
    return pyzbar.decode(np.ascontiguousarray(image), symbols=[pyzbar.ZBarSymbol.QRCODE])


def _merge_boxes(boxes: List[list], grow: float) -> List[list]:
    """Merges boxes [x0, y0, x1, y1] that overlap once each is grown by ``grow`` times
    its larger side (one QR symbol's modules are split by its light modules)."""
    boxes = [list(b) for b in boxes]
    merged = True
    while merged and len(boxes) > 1:
        merged = False
        for i in range(len(boxes)):
            a = boxes[i]
            for j in range(i + 1, len(boxes)):
                b = boxes[j]
                g = grow * max(a[2] - a[0], a[3] - a[1], b[2] - b[0], b[3] - b[1])
                if (a[0] - g < b[2] and b[0] - g < a[2] and a[1] - g < b[3] and b[1] - g < a[3]):
                    boxes[i] = [min(a[0], b[0]), min(a[1], b[1]), max(a[2], b[2]), max(a[3], b[3])]
                    del boxes[j]
                    merged = True
                    break
            if merged:
                break
    return boxes


def candidate_regions(binary: np.ndarray, cell: int = 8, margin: float = 0.25,
                      max_regions: int = 8) -> List[Tuple[int, int, int, int]]:
    """Boxes (x0, y0, x1, y1), pixels, around the clusters of dark pixels of ``binary``.

    The image is pooled into ``cell`` x ``cell`` cells (a cell is dark when any of its
    pixels is); neighbouring dark cells form a cluster, clusters closer than 30 % of
    their size are merged (a symbol's light modules split its dark ones), and each
    box gets ``margin`` of its size (plus one cell) around it, for zbar's quiet zone.
    At most ``max_regions`` boxes, the ones with most dark cells first (and only the
    4 ``max_regions`` largest clusters are merged)."""
    import cv2
    h, w = binary.shape
    sw, sh = max(1, w // cell), max(1, h // cell)
    pooled = cv2.resize(binary, (sw, sh), interpolation=cv2.INTER_AREA) < 255
    if not pooled.any():
        return []
    grown = cv2.dilate(pooled.astype(np.uint8), np.ones((3, 3), np.uint8))
    n, labels, stats, _ = cv2.connectedComponentsWithStats(grown, connectivity=8)
    sx, sy = w / float(sw), h / float(sh)
    dark = np.bincount(labels[pooled], minlength=n)       # dark cells per cluster
    # a busy frame: only the largest clusters (merging is quadratic in their number)
    keep = [i for i in np.argsort(dark[1:])[::-1][:4 * max_regions] + 1]
    boxes = []
    for i in keep:
        x, y, bw, bh, _ = stats[i]
        boxes.append([x * sx, y * sy, (x + bw) * sx, (y + bh) * sy, int(dark[i])])
    merged = _merge_boxes([b[:4] for b in boxes], 0.3)
    weight = []
    for m in merged:   # dark cells of the clusters inside each merged box
        weight.append(sum(b[4] for b in boxes if b[0] >= m[0] and b[2] <= m[2]
                          and b[1] >= m[1] and b[3] <= m[3]))
    order = np.argsort(weight)[::-1][:max_regions]
    out = []
    for k in order:
        x0, y0, x1, y1 = merged[k]
        pad = margin * max(x1 - x0, y1 - y0) + cell
        out.append((max(0, int(x0 - pad)), max(0, int(y0 - pad)),
                    min(w, int(math.ceil(x1 + pad))), min(h, int(math.ceil(y1 + pad)))))
    return out


def _order_corners(q: np.ndarray) -> np.ndarray:
    """Four points ordered top-left, top-right, bottom-right, bottom-left (image axes)."""
    c = q.mean(axis=0)
    q = q[np.argsort(np.arctan2(q[:, 1] - c[1], q[:, 0] - c[0]))]
    return np.roll(q, -int(np.argmin(q.sum(axis=1))), axis=0)


def marker_quad(crop: np.ndarray, threshold: int = REPORT_THRESHOLD) -> Optional[np.ndarray]:
    """The four corners (4 x 2 float32, crop pixels, ordered clockwise from top-left) of
    the printed marker in a grey crop, or None.

    The marker is its dark modules plus its light paper, which is lighter than the
    wall behind it: pixels darker than ``threshold`` or lighter than halfway between
    the crop's border (the wall) and its brightest, closed, give the marker's blob;
    its convex hull reduced to 4 vertices is the quadrilateral. Without a lighter
    paper (or when the blob touches the crop's edge) the hull of all the dark modules
    is used."""
    return _marker_outline(crop, threshold)[0]


def _marker_outline(crop: np.ndarray, threshold: int):
    """:func:`marker_quad`'s quadrilateral (or None) and whether it is the light paper's
    outline (True) or the dark modules' hull (False)."""
    import cv2
    border = np.concatenate([crop[0], crop[-1], crop[:, 0], crop[:, -1]])
    background = float(np.median(border))
    bright = float(np.percentile(crop, 98))
    dark = crop <= threshold
    if not dark.any():
        return None, False
    kernel = np.ones((3, 3), np.uint8)
    candidates = []
    if bright - background >= 20:
        blob = (dark | (crop > 0.5 * (background + bright))).astype(np.uint8)
        candidates.append((cv2.morphologyEx(blob, cv2.MORPH_CLOSE, kernel), True))
    candidates.append((cv2.morphologyEx(dark.astype(np.uint8), cv2.MORPH_CLOSE, kernel), False))
    h, w = crop.shape
    for blob, paper in candidates:
        contours, _ = cv2.findContours(blob, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        if not contours:
            continue
        # the paper is one blob; the dark modules are many, split by the light ones
        c = max(contours, key=cv2.contourArea) if paper else np.vstack(contours)
        x, y, bw, bh = cv2.boundingRect(c)
        if x == 0 or y == 0 or x + bw >= w or y + bh >= h or min(bw, bh) < 8:
            continue
        hull = cv2.convexHull(c)
        q = cv2.approxPolyDP(hull, 0.04 * cv2.arcLength(hull, True), True).reshape(-1, 2)
        if len(q) != 4:
            q = cv2.boxPoints(cv2.minAreaRect(c))
        return _order_corners(q.astype(np.float32)), paper
    return None, False


def rectify(crop: np.ndarray, quad: np.ndarray, side: Optional[int] = None):
    """The quadrilateral ``quad`` of the grey ``crop`` warped to a square of ``side``
    pixels (default: 3x the quad's longest side, 96 to 320 px) inside a light margin of
    1/6 of the side, binarised with Otsu's threshold: a fronto-parallel, larger symbol
    for zbar, whose own sampling struggles with perspective and small modules.

    Returns the binary image and the 3 x 3 homography from crop to image pixels."""
    import cv2
    q = np.asarray(quad, dtype=np.float32).reshape(4, 2)
    if side is None:
        longest = max(np.linalg.norm(q[i] - q[(i + 1) % 4]) for i in range(4))
        side = int(np.clip(3 * longest, 96, 320))
    m = side // 6
    dst = np.float32([[m, m], [m + side, m], [m + side, m + side], [m, m + side]])
    h = cv2.getPerspectiveTransform(q, dst)
    light = int(np.percentile(crop, 98))
    warped = cv2.warpPerspective(crop, h, (side + 2 * m, side + 2 * m), flags=cv2.INTER_LINEAR,
                                 borderMode=cv2.BORDER_CONSTANT, borderValue=light)
    return cv2.threshold(warped, 0, 255, cv2.THRESH_BINARY | cv2.THRESH_OTSU)[1], h


# ------------------------------------------------------------------ module grid
# The far markers: a few pixels per module, blurred by the renderer's texture filtering.
# zbar samples one pixel per module and loses them; knowing what every QR symbol looks
# like (its function patterns) we fit the symbol's module grid to the image, read each
# module as the reflectance that best explains the pixels over it, and hand zbar a clean
# synthetic symbol (zbar still does the Reed-Solomon decoding, so a wrong read decodes
# nothing rather than something wrong).

GRID_VERSIONS = (1, 2, 3, 4)   # QR versions the grid stage tries (21 to 33 modules)
_GRID_PPM = 6                  # px per module of the function-pattern template
_GRID_MARGIN = 2               # modules around the symbol in the template (border + unknown)
_GRID_FIT_PPM = 2.0            # px per module of the rectified region the fit runs on
_GRID_MAX_ERROR = 0.15         # function-pattern modules read wrong: above it, no grid
_GRID_BLUR = 0.5               # template blur (Gaussian sigma, modules)
_GRID_SHARP = 3.0              # px per module from which a module is read at its centre
_GRID_ITERATIONS = 6           # Gauss-Newton steps of the grid fit, at most
_GRID_STEP_TOL = 1e-3          # ... until no parameter moves more than this (normalised)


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


def _sample(img: np.ndarray, x: np.ndarray, y: np.ndarray, interpolation: int) -> np.ndarray:
    """``img`` at the points (x, y) (pixels, any number of them: cv2.remap takes maps of
    under 32767 columns, so they are folded into rows)."""
    import cv2
    n = x.size
    cols = 1024
    rows = -(-n // cols)
    mx = np.zeros(rows * cols, np.float32)
    my = np.zeros(rows * cols, np.float32)
    mx[:n], my[:n] = x.ravel(), y.ravel()
    out = cv2.remap(img, mx.reshape(rows, cols), my.reshape(rows, cols), interpolation,
                    borderMode=cv2.BORDER_REPLICATE)
    return out.ravel()[:n]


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
    for _ in range(iterations):
        xh = xn @ delta[:2, :2].T + delta[:2, 2]
        den = xn @ delta[2, :2] + 1.0
        u, v = xh[:, 0] / den, xh[:, 1] / den
        mu, mv = s * u + c, s * v + c
        inside = (mu >= 0) & (mu <= side - 1) & (mv >= 0) & (mv <= side - 1)
        mu, mv = mu[inside], mv[inside]
        known = _sample(msk, mu, mv, cv2.INTER_NEAREST) > 0
        if known.sum() < 32:
            return None
        mu, mv = mu[known], mv[known]
        t = _sample(img, mu, mv, cv2.INTER_LINEAR).astype(np.float64)
        tu = s * _sample(gx, mu, mv, cv2.INTER_LINEAR)     # d template / d u
        tv = s * _sample(gy, mu, mv, cv2.INTER_LINEAR)
        sel = np.flatnonzero(inside)[known]
        xa, ya, d, uu, vv = xn[sel, 0], xn[sel, 1], den[sel], u[sel], v[sel]
        b = gain[1]
        jac = np.stack([b * tu * xa / d, b * tu * ya / d, b * tu / d,
                        b * tv * xa / d, b * tv * ya / d, b * tv / d,
                        -b * (tu * uu + tv * vv) * xa / d, -b * (tu * uu + tv * vv) * ya / d,
                        np.ones_like(t), t], axis=1)
        r = gain[0] + b * t - y[sel]
        jtj = jac.T @ jac
        jtj[np.diag_indices(10)] *= 1.0 + damping
        jtj[np.diag_indices(10)] += 1e-9
        ok, step = cv2.solve(jtj, -jac.T @ r, flags=cv2.DECOMP_CHOLESKY)
        if not ok:
            return None
        step = step.ravel()
        delta = delta + np.array([[step[0], step[1], step[2]], [step[3], step[4], step[5]],
                                  [step[6], step[7], 0.0]])
        gain = gain + step[8:]
        if not np.all(np.isfinite(delta)) or gain[1] <= 0:
            return None
        if np.abs(step[:8]).max() < _GRID_STEP_TOL:
            break
    return np.linalg.inv(norm) @ delta @ norm @ h_ct


def fit_module_grid(grey: np.ndarray, quad: np.ndarray, paper: bool = True,
                    versions: Sequence[int] = GRID_VERSIONS) -> Optional[ModuleGrid]:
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
    # a large symbol is fitted on a smaller copy (the fit needs ~3 px per module; the
    # quad spans at least 23 modules, a version 1 symbol and its border)
    f = min(1.0, _GRID_SHARP * 23 / max(1.0, math.sqrt(abs(cv2.contourArea(q)))))
    if f < 0.75:
        small_grey = cv2.resize(grey, None, fx=f, fy=f, interpolation=cv2.INTER_AREA)
        fx, fy = small_grey.shape[1] / grey.shape[1], small_grey.shape[0] / grey.shape[0]
        to_small = np.array([[fx, 0, 0.5 * fx - 0.5], [0, fy, 0.5 * fy - 0.5], [0, 0, 1]])
        q_small = cv2.perspectiveTransform(q.reshape(-1, 1, 2), to_small).reshape(4, 2)
        grid = fit_module_grid(small_grey, q_small, paper, versions)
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
    # dark modules' hull need not reach it (then it is completed as a parallelogram)
    outlines = []
    for rot in range(4):
        r = np.roll(q, rot, axis=0)
        outlines.append(r)
        if not paper:
            outlines.append(np.float32([r[0], r[1], r[1] + r[3] - r[0], r[3]]))
    # version and orientation: the best correlation on the known modules, the crop
    # rectified onto the small template
    given = 1 if paper else 0
    best = None
    for v in versions:
        small, small_mask = _grid_template(v)[2:4]
        t = small[small_mask] - small[small_mask].mean()
        t /= np.linalg.norm(t)
        for corners_img in outlines:
            rect = cv2.warpPerspective(g, shrink @ start(corners_img, v, given), small.shape[::-1],
                                       flags=cv2.INTER_LINEAR, borderValue=0.5)[small_mask]
            rect = rect - rect.mean()
            score = float(rect @ t) / max(1e-9, float(np.linalg.norm(rect)))   # correlation
            if best is None or score > best[0]:
                best = (score, v, corners_img)
    if best is None:
        return None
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
        if found.function_error <= 0.02:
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
    import cv2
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
    ys, xs = np.mgrid[y0:y1 + 1, x0:x1 + 1]
    k2 = subsamples * subsamples
    off = ((np.arange(subsamples) + 0.5) / subsamples - 0.5) * footprint
    ox, oy = np.meshgrid(off, off)
    sx = xs.reshape(-1, 1) + ox.reshape(1, -1)
    sy = ys.reshape(-1, 1) + oy.reshape(1, -1)
    uv = cv2.perspectiveTransform(np.stack([sx.ravel(), sy.ravel()], -1).reshape(-1, 1, 2),
                                  grid.homography).reshape(-1, 2)
    u = np.floor(uv[:, 0]).astype(int).reshape(sx.shape)
    v = np.floor(uv[:, 1]).astype(int).reshape(sx.shape)
    # only the pixels whose whole footprint is on the paper
    whole = ((u >= -1) & (u <= n) & (v >= -1) & (v <= n)).all(axis=1)
    u, v, y = u[whole], v[whole], g[ys, xs].ravel()[whole]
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
    # normal equations of the weights matrix, from its subsample pairs (it is sparse)
    rows = ~pure
    c = col[rows]
    pairs = (c[:, :, None] >= 0) & (c[:, None, :] >= 0)
    ij = (c[:, :, None] * nd + c[:, None, :])[pairs]
    lhs = np.bincount(ij, minlength=nd * nd).reshape(nd, nd) / float(k2 * k2)
    resid = ((y - gain[0]) / gain[1] - predicted)[rows]
    rhs = np.bincount(c[c >= 0], weights=np.repeat(resid, k2)[(c >= 0).ravel()],
                      minlength=nd) / float(k2)
    lhs[np.diag_indices(nd)] += prior
    ok, solution = cv2.solve(lhs, (rhs + prior * 0.5).reshape(-1, 1), flags=cv2.DECOMP_CHOLESKY)
    if not ok:
        return _centre_read(g, grid)
    reflectance[~fixed] = solution.ravel()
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


def _symbols(decoded, stage, offset=(0, 0), to_region=None) -> List[Symbol]:
    """:class:`Symbol` records from pyzbar's, outlines moved to frame pixels."""
    out = []
    for d in decoded:
        pts = np.array([(p.x, p.y) for p in d.polygon], dtype=float).reshape(-1, 2)
        if to_region is not None and len(pts):
            pts = to_region(pts)
        pts = pts + np.asarray(offset, dtype=float)
        out.append(Symbol(d.data.decode('utf-8', errors='replace'),
                          tuple((int(round(x)), int(round(y))) for x, y in pts), stage))
    return out


class QRDetector:
    """The decoding pipeline: ``detect(image, encoding)`` returns the :class:`Symbol` list.

    :param threshold: the report's fixed binarisation threshold (grey levels).
    :param stages: names from :data:`STAGES`, tried in order on each region until one
        decodes; ``binary`` is the report's threshold-then-zbar.
    :param roi: scan regions of interest (True) or, for ``binary`` and ``grey``, the
        whole frame as the report did (False).
    :param max_dark_fraction: a frame with more dark pixels than this is scanned whole.
    """

    def __init__(self, threshold: int = REPORT_THRESHOLD,
                 stages: Sequence[str] = DEFAULT_STAGES, roi: bool = True,
                 max_dark_fraction: float = 0.25, max_regions: int = 8):
        threshold = int(threshold)
        if not 0 <= threshold <= 255:
            raise ValueError('threshold must be a grey level 0..255, got %r' % threshold)
        stages = tuple(stages)
        bad = [s for s in stages if s not in STAGES]
        if bad or not stages:
            raise ValueError('unknown or no stages %r (known: %s)' % (bad, ', '.join(STAGES)))
        self.threshold = threshold
        self.stages = stages
        self.roi = bool(roi)
        self.max_dark_fraction = float(max_dark_fraction)
        self.max_regions = int(max_regions)

    def detect(self, image: np.ndarray, encoding: str = 'rgb8') -> List[Symbol]:
        """Every QR symbol decoded in ``image`` (sensor_msgs ``encoding``).

        Raises :class:`ImageFormatError` for an image it cannot use."""
        return self.detect_grey(grey_image(image, encoding))

    def detect_grey(self, grey: np.ndarray) -> List[Symbol]:
        """Like :meth:`detect`, from the 8-bit grey image."""
        binary = binarize(grey, self.threshold)
        too_dark = np.count_nonzero(binary == 0) > self.max_dark_fraction * binary.size
        if self.roi and not too_dark:
            return self._regions(grey, binary, self.stages)
        for stage in self.stages:
            if stage in _WHOLE_FRAME:
                found = _symbols(zbar_decode(binary if stage == 'binary' else grey), stage)
                if found:
                    return found
        if too_dark:    # no useful regions in a frame this dark
            return []
        return self._regions(grey, binary, [s for s in self.stages if s in _REGIONAL])

    def _regions(self, grey, binary, stages) -> List[Symbol]:
        """Tries ``stages`` in order on each candidate region; keeps the first success."""
        found: List[Symbol] = []
        if not stages:
            return found
        h, w = binary.shape
        for x0, y0, x1, y1 in candidate_regions(binary, max_regions=self.max_regions):
            region = binary[y0:y1, x0:x1]
            # dark modules on the frame's edge: the symbol is cut (the camera is too
            # close); only the cheap report stage tries it
            cut = ((y0 == 0 and not region[0].all()) or (y1 == h and not region[-1].all())
                   or (x0 == 0 and not region[:, 0].all())
                   or (x1 == w and not region[:, -1].all()))
            for stage in stages:
                if cut and stage in _REGIONAL:
                    continue
                got = self._stage(stage, grey[y0:y1, x0:x1], region)
                if got:
                    found.extend(_symbols(got[0], stage, (x0, y0), got[1]))
                    break
        return found

    def _stage(self, stage, grey, binary):
        """zbar's records for one stage on one region and the map of their points back
        to region pixels (None: identity), or None when it found nothing."""
        import cv2
        if stage == 'binary':
            # a light frame around the crop: zbar needs the quiet zone, even at the edge
            pad = 8
            b = cv2.copyMakeBorder(binary, pad, pad, pad, pad, cv2.BORDER_CONSTANT, value=255)
            decoded, back = zbar_decode(b), (lambda p: p - pad)
        elif stage == 'grey':
            decoded, back = zbar_decode(grey), None
        elif stage == 'upscaled':
            # 2x, but not beyond _UPSCALED_MAX px: large regions have large modules
            f = min(2.0, _UPSCALED_MAX / float(max(grey.shape)))
            if f < 1.25:
                return None
            up = cv2.resize(grey, None, fx=f, fy=f, interpolation=cv2.INTER_CUBIC)
            decoded, back = zbar_decode(up), (lambda p: p / f)
        elif stage == 'grid':
            quad, paper = _marker_outline(grey, self.threshold)
            grid = None if quad is None else fit_module_grid(grey, quad, paper)
            if grid is None:
                return None
            ppm, quiet = 3, 4      # px per module, quiet-zone modules of the clean symbol
            dark = read_modules(grey, grid)
            decoded = zbar_decode(module_image(dark, ppm, quiet))
            if not decoded:     # a second reading, the grid fitted on the whole symbol
                grid = refit_module_grid(grey, grid, dark)
                decoded = zbar_decode(module_image(read_modules(grey, grid), ppm, quiet))
            back = (lambda p: grid.to_image((p + 0.5) / ppm - quiet))
        else:   # rectified
            quad = marker_quad(grey, self.threshold)
            if quad is None:
                return None
            warped, h = rectify(grey, quad)
            inv = np.linalg.inv(h)
            decoded = zbar_decode(warped)
            back = (lambda p: cv2.perspectiveTransform(
                p.reshape(-1, 1, 2).astype(np.float64), inv).reshape(-1, 2))
        return (decoded, back) if decoded else None


_WHOLE_FRAME = ('binary', 'grey')      # stages that can scan a whole frame
_REGIONAL = ('grid', 'rectified', 'upscaled')   # stages that need a region
_UPSCALED_MAX = 400                     # px, longer side of an upscaled region


# ------------------------------------------------------------------ geometry
# Where a marker is seen from: the unit tests and the benchmark place the robot with
# these, and they give the ground truth of what the camera should decode.

CAMERA_X = 0.165      # m, camera ahead of base_link (URDF)
CAMERA_Z = 0.077      # m, camera height above the ground
CAMERA_HFOV = 1.39    # rad, horizontal field of view (the report's)
CAMERA_PITCH = 0.25   # rad, the camera's optical axis above the horizontal (URDF)


def viewing_pose(marker, distance: float, angle: float, bearing: float = 0.0,
                 camera_x: float = CAMERA_X) -> Tuple[float, float, float]:
    """The base_link pose (x, y, yaw) whose camera sees ``marker`` from ``distance`` m
    (horizontal, camera to the marker's centre) at viewing ``angle`` rad off the
    marker's normal (positive counter-clockwise seen from above), with the marker
    ``bearing`` rad left of the optical axis."""
    a = marker.facing + angle
    cx, cy = marker.x + distance * math.cos(a), marker.y + distance * math.sin(a)
    yaw = a + math.pi - bearing
    return cx - camera_x * math.cos(yaw), cy - camera_x * math.sin(yaw), yaw


def _wrap(a: float) -> float:
    """The angle ``a`` in (-pi, pi]."""
    return math.atan2(math.sin(a), math.cos(a))


def robot_fits(world, x: float, y: float, radius: float = 0.2) -> bool:
    """True when a disc of ``radius`` m at (x, y) is inside the world and touches no solid
    (the robot's base is 0.165 m in radius)."""
    if not world.inside(x, y):
        return False
    rays = world.raycast(x, y, np.linspace(-math.pi, math.pi, 48, endpoint=False), radius)
    return not np.isfinite(rays).any()


def markers_in_view(world, pose, hfov: float = CAMERA_HFOV, max_distance: float = 8.0,
                    camera_x: float = CAMERA_X):
    """The markers whose centre the camera of base_link ``pose`` (x, y, yaw) sees: a list
    of (marker, distance m, viewing angle rad, bearing rad) for the markers within the
    horizontal field of view, in front of their printed side, with a clear line of
    sight (to the centre and both edges) and closer than ``max_distance``."""
    x, y, yaw = pose
    cx, cy = x + camera_x * math.cos(yaw), y + camera_x * math.sin(yaw)
    out = []
    for m in world.markers:
        dx, dy = cx - m.x, cy - m.y
        d = math.hypot(dx, dy)
        angle = _wrap(math.atan2(dy, dx) - m.facing)
        bearing = _wrap(math.atan2(-dy, -dx) - yaw)
        if d > max_distance or abs(angle) >= math.pi / 2 or abs(bearing) > hfov / 2:
            continue
        ex, ey = -math.sin(m.facing) * m.size / 2, math.cos(m.facing) * m.size / 2
        clear = True
        for px, py in ((m.x, m.y), (m.x + ex, m.y + ey), (m.x - ex, m.y - ey)):
            r = math.hypot(px - cx, py - cy)
            hit = world.raycast(cx, cy, [math.atan2(py - cy, px - cx)], r + 0.5)[0]
            clear = clear and hit >= r - 0.03
        if clear:
            out.append((m, d, angle, bearing))
    return out
