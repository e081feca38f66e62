"""Image stages of the QR detector: grey conversion, binarisation, regions of interest,
the marker's outline and its rectification, and the decoders' calls (zbar).

Every function takes and returns numpy arrays (no rospy): :mod:`.detector` chains them.
The report's pipeline is grey-scale, the fixed threshold 50 (:func:`binarize`), zbar.
"""
import math
from dataclasses import dataclass
from typing import List, Optional, Tuple

import numpy as np

__all__ = ['REPORT_THRESHOLD', 'SUPPORTED_ENCODINGS', 'ImageFormatError', 'Symbol',
           'bytes_per_pixel', 'grey_image', 'binarize', 'zbar_decode', 'candidate_regions',
           'marker_quad', 'marker_outline', 'percentile_u8', 'order_corners', 'rectify', 'zxing_decode',
           'zxing_available', 'zoom_region']

REPORT_THRESHOLD = 50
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


def _merge_boxes(boxes: List[list], grow: float, max_side: float = float('inf')) -> List[list]:
    """Merges boxes [x0, y0, x1, y1] that overlap once each is grown by ``grow`` times
    its larger side (one QR symbol's modules are split by its light modules), unless
    their union would be more than ``max_side`` on a side (then it is not one symbol)."""
    boxes = [list(b) for b in boxes]
    merged = True
    while merged and len(boxes) > 1:
        merged = False
        for i in range(len(boxes)):
            a = boxes[i]
            for j in range(i + 1, len(boxes)):
                b = boxes[j]
                g = grow * max(a[2] - a[0], a[3] - a[1], b[2] - b[0], b[3] - b[1])
                if (a[0] - g < b[2] and b[0] - g < a[2] and a[1] - g < b[3] and b[1] - g < a[3]
                        and max(a[2], b[2]) - min(a[0], b[0]) <= max_side
                        and max(a[3], b[3]) - min(a[1], b[1]) <= max_side):
                    boxes[i] = [min(a[0], b[0]), min(a[1], b[1]), max(a[2], b[2]), max(a[3], b[3])]
                    del boxes[j]
                    merged = True
                    break
            if merged:
                break
    return boxes


def candidate_regions(binary: np.ndarray, cell: int = 8, margin: float = 0.25,
                      max_regions: int = 8, max_merged: float = float('inf')
                      ) -> List[Tuple[int, int, int, int]]:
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
    if h >= cell and w >= cell:
        # a cell's minimum: the rows' in numpy (8 rows at a time), then the columns' by
        # an 8-wide erosion read every 8th column (a quarter of an area resize's CPU; a
        # last partial row or column of cells is left out)
        rows = binary[:sh * cell, :sw * cell].reshape(sh, cell, sw * cell).min(axis=1)
        pooled = cv2.erode(rows, np.ones((1, cell), np.uint8), anchor=(0, 0))[:, ::cell] < 255
        sx = sy = float(cell)
    else:
        pooled = cv2.resize(binary, (sw, sh), interpolation=cv2.INTER_AREA) < 255
        sx, sy = w / float(sw), h / float(sh)
    if not pooled.any():
        return []
    grown = cv2.dilate(pooled.astype(np.uint8), np.ones((3, 3), np.uint8))
    n, labels, stats, _ = cv2.connectedComponentsWithStats(grown, connectivity=8)
    dark = np.bincount(labels[pooled], minlength=n)       # dark cells per cluster
    # a busy frame: only the largest clusters (merging is quadratic in their number)
    keep = [i for i in np.argsort(dark[1:])[::-1][:4 * max_regions] + 1]
    boxes = []
    for i in keep:
        x, y, bw, bh, _ = stats[i]
        boxes.append([x * sx, y * sy, (x + bw) * sx, (y + bh) * sy, int(dark[i])])
    merged = _merge_boxes([b[:4] for b in boxes], 0.3, max_merged)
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


def order_corners(q: np.ndarray) -> np.ndarray:
    """Four points ordered top-left, top-right, bottom-right, bottom-left (image axes)."""
    c = q.mean(axis=0)
    q = q[np.argsort(np.arctan2(q[:, 1] - c[1], q[:, 0] - c[0]))]
    return np.roll(q, -int(np.argmin(q.sum(axis=1))), axis=0)


def percentile_u8(img: np.ndarray, q) -> float:
    """The ``q``-th percentile (0-100) of a uint8 image's grey levels, from its histogram
    (a fiftieth of np.percentile's sort on a marker-sized crop); the lower level on a tie.
    ``q`` a sequence: an array of them, from the one histogram."""
    import cv2
    # OpenCV's histogram: a fifth of np.bincount's CPU on a 300 x 300 crop, same counts
    hist = cv2.calcHist([np.ascontiguousarray(img, np.uint8)], [0], None, [256], [0, 256])
    levels = np.searchsorted(np.cumsum(hist.ravel()), np.asarray(q, float) / 100.0 * img.size)
    return float(levels) if levels.ndim == 0 else levels.astype(float)


def marker_quad(crop: np.ndarray, threshold: int = REPORT_THRESHOLD) -> Optional[np.ndarray]:
    """The four corners (4 x 2 float32, crop pixels, ordered clockwise from top-left) of
    the printed marker in a grey crop, or None.

    The marker is its dark modules plus its light paper, which is lighter than the
    wall behind it: pixels darker than ``threshold`` or lighter than halfway between
    the crop's border (the wall) and its brightest, closed, give the marker's blob;
    its convex hull reduced to 4 vertices is the quadrilateral. Without a lighter
    paper (or when the blob touches the crop's edge) the hull of all the dark modules
    is used."""
    return marker_outline(crop, threshold)[0]


def marker_outline(crop: np.ndarray, threshold: int):
    """:func:`marker_quad`'s quadrilateral (or None) and whether it is the light paper's
    outline (True) or the dark modules' hull (False)."""
    import cv2
    border = np.concatenate([crop[0], crop[-1], crop[:, 0], crop[:, -1]])
    background = float(np.median(border))
    bright = percentile_u8(crop, 98.0)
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
        return order_corners(q.astype(np.float32)), paper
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


def zxing_available() -> bool:
    """True when the zxing-cpp Python module (PyPI ``zxing-cpp``) can be imported."""
    try:
        import zxingcpp  # noqa: F401
    except ImportError:
        return False
    return True


def zxing_decode(grey: np.ndarray, try_downscale: bool = True, try_invert: bool = True,
                 located: Optional[list] = None
                 ) -> List[Tuple[str, Tuple[Tuple[int, int], ...]]]:
    """zxing-cpp's QR symbols in a grey image: (text, outline corners in pixels) for each
    one it decoded (its local-average binarisation; with ``try_invert`` a second pass
    on the inverted image when the first reads nothing, with ``try_downscale``
    downscaled tries; Reed-Solomon checked); [] when zxing-cpp is not installed.
    ``located``: a list that gets the outline of each symbol zxing-cpp found (its finder
    patterns and grid) but could not decode (a checksum or format error)."""
    try:
        import zxingcpp
    except ImportError:
        return []
    out = []
    for r in zxingcpp.read_barcodes(np.ascontiguousarray(grey),
                                    formats=zxingcpp.BarcodeFormat.QRCode,
                                    try_downscale=try_downscale, try_invert=try_invert,
                                    return_errors=located is not None):
        p = r.position
        corners = tuple((int(q.x), int(q.y)) for q in (p.top_left, p.top_right,
                                                       p.bottom_right, p.bottom_left))
        if r.valid:
            out.append((r.text, corners))
        elif located is not None:
            located.append(corners)
    return out


def zoom_region(crop: np.ndarray, max_side: int = 300, pad: int = 8):
    """The grey ``crop`` enlarged for zxing-cpp: 2x by bicubic interpolation (at most to
    ``max_side`` px), inside a ``pad`` px replicated border (the quiet zone of a symbol
    at the crop's edge). A far marker's modules of 1.5-2 px become 3-4 px, enough for
    zxing-cpp's sampling (bench/bench_qr.py: it then reads a sixth of the frames zxing-cpp
    misses whole). Returns the image and the scale; a crop already large enough (under
    1.25x) is returned at scale 1, for its inverted pass (its normal one already failed
    on the whole frame)."""
    import cv2
    f = min(2.0, max_side / float(max(crop.shape)))
    if f < 1.25:
        f, up = 1.0, crop
    else:
        up = cv2.resize(crop, None, fx=f, fy=f, interpolation=cv2.INTER_CUBIC)
    return cv2.copyMakeBorder(up, pad, pad, pad, pad, cv2.BORDER_REPLICATE), f
