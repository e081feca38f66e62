"""QR marker detection: an image array in, the decoded symbols out (the report's OpenCV node).

The report's pipeline is: grey-scale, binarise with the fixed threshold 50, scan the
binary image with zbar, publish every symbol found. :class:`QRDetector` keeps that
as its first stage and makes it cheap and longer-ranged:

* **regions of interest**: after the threshold only the dark pixels (<= 50) can be
  QR modules; :func:`candidate_regions` groups them on a coarse grid and zbar scans
  those crops instead of the whole 1280x720 frame: the same symbols for ~2 ms a frame
  instead of ~10-15 ms. A frame whose dark pixels cover too much of it is scanned
  whole, as in the report.
* **fallback stages**, tried on a region only when the previous ones decoded
  nothing in it: ``rectified`` finds the marker's quadrilateral, warps it to a
  fronto-parallel square at several pixels per module (:func:`rectify`) and
  binarises that with Otsu's threshold; ``upscaled`` hands zbar the grey region
  enlarged 2x; ``grey`` the raw grey region (zbar's own binarisation). On the
  simulator's frames the report's stage alone decodes reliably to ~1 m (0-45 deg
  off the marker's normal); with ``rectified`` and ``upscaled`` (the default) to
  2-2.5 m, most frames to 3 m head-on, for ~3 ms a frame.

The stage names are the values of the node's ``~stages`` parameter; the benchmark
``bench/bench_qr.py`` measures what each one buys. Nothing here imports rospy.
"""
import math
from dataclasses import dataclass
from typing import List, Optional, Sequence, Tuple

import numpy as np

__all__ = ['REPORT_THRESHOLD', 'STAGES', 'DEFAULT_STAGES', 'SUPPORTED_ENCODINGS',
           'ImageFormatError', 'Symbol', 'QRDetector', 'bytes_per_pixel', 'grey_image', 'binarize',
           'candidate_regions', 'marker_quad', 'rectify', 'zbar_decode', 'viewing_pose',
           'robot_fits', 'markers_in_view']

REPORT_THRESHOLD = 50
STAGES = ('binary', 'rectified', 'grey', 'upscaled')
# the node's default: the report's stage, then the two that buy the most envelope
DEFAULT_STAGES = ('binary', 'rectified', 'upscaled')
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
    paper (or when the blob touches the crop's edge) the dark modules' hull is used."""
    import cv2
    border = np.concatenate([crop[0], crop[-1], crop[:, 0], crop[:, -1]])
    background = float(np.median(border))
    bright = float(np.percentile(crop, 98))
    dark = crop <= threshold
    if not dark.any():
        return None
    kernel = np.ones((3, 3), np.uint8)
    candidates = []
    if bright - background >= 20:
        blob = (dark | (crop > 0.5 * (background + bright))).astype(np.uint8)
        candidates.append(cv2.morphologyEx(blob, cv2.MORPH_CLOSE, kernel))
    candidates.append(cv2.morphologyEx(dark.astype(np.uint8), cv2.MORPH_CLOSE, kernel))
    h, w = crop.shape
    for blob in candidates:
        contours, _ = cv2.findContours(blob, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        if not contours:
            continue
        c = max(contours, key=cv2.contourArea)
        x, y, bw, bh = cv2.boundingRect(c)
        if x == 0 or y == 0 or x + bw >= w or y + bh >= h or min(bw, bh) < 8:
            continue
        hull = cv2.convexHull(c)
        q = cv2.approxPolyDP(hull, 0.04 * cv2.arcLength(hull, True), True).reshape(-1, 2)
        if len(q) != 4:
            q = cv2.boxPoints(cv2.minAreaRect(c))
        return _order_corners(q.astype(np.float32))
    return None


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
_REGIONAL = ('rectified', 'upscaled')   # stages that need a region
_UPSCALED_MAX = 400                     # px, longer side of an upscaled region


# ------------------------------------------------------------------ geometry
# Where a marker is seen from: the unit tests and the benchmark place the robot with
# these, and they give the ground truth of what the camera should decode.

CAMERA_X = 0.165      # m, camera ahead of base_link (URDF)
CAMERA_Z = 0.077      # m, camera height above the ground
CAMERA_HFOV = 1.39    # rad, horizontal field of view (the report's)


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
