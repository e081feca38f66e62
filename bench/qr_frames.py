"""Foreign QR frames for the benchmark and the unit tests: textures the simulator never
used, rendered with a camera model of our own, crossed with degradations.

The camera is the robot's: 1280 x 720 pixels, horizontal field of view 1.39 rad (fx =
fy = 767 px), a pinhole. The marker is a 0.16 m square (the texture, its own quiet
zone included) at ``distance`` m along the optical axis, turned ``angle`` rad about the
vertical off facing the camera, anywhere in the image; the texture's homography into
the frame is rendered 3x supersampled and area-averaged (a filtered texture). Then the
degradation of the frame's condition class. Everything is seeded: the same seed gives
the same frames, byte for byte.
"""
import math
import os
from dataclasses import dataclass
from typing import List, Optional, Tuple

import cv2
import numpy as np

WIDTH, HEIGHT = 1280, 720
HFOV = 1.39                              # rad, the robot's camera (urdf, SimConfig)
FX = (WIDTH / 2.0) / math.tan(HFOV / 2)  # px
MARKER_SIZE = 0.16                       # m, the printed marker's side
DATA_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', '..', 'shared',
                        'data', 'qr')
if not os.path.isdir(DATA_DIR):
    DATA_DIR = '/work/shared/data/qr'

# condition classes of the frames with a marker
CONDITIONS = ('clean', 'blur', 'noise', 'low contrast', 'gradient', 'jpeg', 'clutter',
              'barcodes', 'inverted')
# backgrounds of the frames without a marker
EMPTY_BACKGROUNDS = ('plain', 'clutter', 'barcodes', 'gradient')
DISTANCES = (1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0)    # m
ANGLES = (0, 15, 30, 45, 60)                      # deg


@dataclass
class Texture:
    """A QR marker image (uint8, 0 ink .. 255 paper) and the text it encodes."""
    name: str
    image: np.ndarray
    text: str


@dataclass
class Frame:
    """One benchmark frame: the grey image, its condition, and the truth (None: no marker)."""
    grey: np.ndarray
    condition: str
    text: Optional[str]
    texture: str = ''
    distance: float = float('nan')
    angle_deg: float = float('nan')
    corners: Optional[np.ndarray] = None


def _qrcode_texture(text: str, version: Optional[int], ec: str, box: int = 8) -> np.ndarray:
    """A symbol of python3-qrcode: ``version`` (None: the smallest), error correction
    ``ec`` (L, M, Q, H), a 2-module quiet zone (a printed marker's paper)."""
    import qrcode
    levels = {'L': qrcode.constants.ERROR_CORRECT_L, 'M': qrcode.constants.ERROR_CORRECT_M,
              'Q': qrcode.constants.ERROR_CORRECT_Q, 'H': qrcode.constants.ERROR_CORRECT_H}
    q = qrcode.QRCode(version=version, error_correction=levels[ec], box_size=box, border=2)
    q.add_data(text)
    q.make(fit=version is None)
    m = np.array(q.get_matrix(), bool)
    return np.kron(np.where(m, 0, 255).astype(np.uint8), np.ones((box, box), np.uint8))


def textures() -> List[Texture]:
    """The foreign textures: the original project's QR_1..QR_10 ("idN"), zbar's example
    and its inverted twin, and python3-qrcode symbols of other versions, error
    correction levels and payloads."""
    out = []
    for n in range(1, 11):
        img = cv2.imread(os.path.join(DATA_DIR, 'QR_%d.png' % n), cv2.IMREAD_GRAYSCALE)
        if img is not None:
            out.append(Texture('QR_%d' % n, img, 'id%d' % n))
    zbar = 'https://github.com/mchehab/zbar'
    for name in ('zbar-qr-code', 'zbar-qr-code-inverted'):
        img = cv2.imread(os.path.join(DATA_DIR, name + '.png'), cv2.IMREAD_GRAYSCALE)
        if img is not None:
            # the 100 px originals, nearest-neighbour enlarged: their modules stay square
            out.append(Texture(name, cv2.resize(img, None, fx=4, fy=4,
                                                interpolation=cv2.INTER_NEAREST), zbar))
    for text, version, ec in (('room 4', 1, 'H'), ('id12', 2, 'L'), ('marker B-7', 2, 'Q'),
                              ('kitchen: shelf 3', 3, 'M'), ('http://example.org/m/42', 3, 'L'),
                              ('ROOM5', 1, 'L'), ('dock station, north wall', 4, 'H'),
                              ('0123456789', 1, 'M')):
        out.append(Texture('qrcode v%d-%s' % (version, ec), _qrcode_texture(text, version, ec),
                           text))
    return out


def _wall(rng, shape) -> np.ndarray:
    """A plain painted wall: one grey level with a faint low-frequency texture (float)."""
    base = rng.uniform(110, 190)
    low = cv2.resize(rng.normal(0, 6, (9, 16)).astype(np.float32), shape[::-1],
                     interpolation=cv2.INTER_CUBIC)
    return np.full(shape, base, np.float32) + low


def _clutter(rng, img) -> None:
    """Posters, furniture edges, printed text and shapes all over ``img`` (in place)."""
    h, w = img.shape
    for _ in range(int(rng.integers(25, 45))):
        kind = rng.integers(0, 4)
        c = float(rng.uniform(10, 245))
        x, y = int(rng.integers(0, w)), int(rng.integers(0, h))
        if kind == 0:
            cv2.rectangle(img, (x, y), (x + int(rng.integers(20, 250)), y + int(rng.integers(20, 200))),
                          c, -1)
        elif kind == 1:
            cv2.circle(img, (x, y), int(rng.integers(8, 80)), c, -1)
        elif kind == 2:
            cv2.line(img, (x, y), (int(rng.integers(0, w)), int(rng.integers(0, h))), c,
                     int(rng.integers(1, 8)))
        else:
            cv2.putText(img, ''.join(chr(int(v)) for v in rng.integers(65, 91, 8)), (x, y),
                        cv2.FONT_HERSHEY_SIMPLEX, float(rng.uniform(0.5, 2.0)), c,
                        int(rng.integers(1, 4)))


def _barcodes(rng, img) -> None:
    """Printed labels: 1D barcodes, checkerboards and random 2D block matrices (the
    things a QR detector's region or grid stage may take for a symbol), in place."""
    h, w = img.shape
    for _ in range(int(rng.integers(8, 16))):
        kind = rng.integers(0, 3)
        x, y = int(rng.integers(0, w - 60)), int(rng.integers(0, h - 60))
        if kind == 0:       # 1D barcode on a white label
            bw, bh = int(rng.integers(60, 220)), int(rng.integers(30, 110))
            bars = np.repeat(rng.random(bw) < 0.5, int(rng.integers(1, 4)))
            sub = img[y:y + bh, x:x + bw]
            sub[:] = np.where(bars[:sub.shape[1]], 20, 235)[None, :]
        else:               # checkerboard or random module matrix (a DataMatrix-like label)
            n = int(rng.integers(10, 30))
            ppm = int(rng.integers(2, 7))
            if kind == 1:
                m = (np.add.outer(np.arange(n), np.arange(n)) % 2).astype(bool)
            else:
                m = rng.random((n, n)) < 0.5
                m[:, 0] = m[-1, :] = True                 # a finder-like L, as DataMatrix has
            block = np.kron(np.where(m, 20, 235), np.ones((ppm, ppm))).astype(np.float32)
            block = cv2.copyMakeBorder(block, ppm, ppm, ppm, ppm, cv2.BORDER_CONSTANT, value=235)
            bh, bw = block.shape
            sub = img[y:y + bh, x:x + bw]
            sub[:] = block[:sub.shape[0], :sub.shape[1]]


def _gradient(rng, img) -> np.ndarray:
    """A light gradient across the frame (a window, a lamp): gain 0.3 .. 1.0."""
    h, w = img.shape
    a = rng.uniform(0, 2 * math.pi)
    ys, xs = np.mgrid[0:h, 0:w].astype(np.float32)
    t = (np.cos(a) * (xs - w / 2) + np.sin(a) * (ys - h / 2)) / (0.5 * math.hypot(w, h))
    lo = rng.uniform(0.3, 0.5)
    gain = lo + (1 - lo) * 0.5 * (t + 1)
    return img * gain


def background(rng, kind: str) -> np.ndarray:
    """A float32 720 x 1280 background: 'plain', 'clutter' or 'barcodes' (on a wall)."""
    img = _wall(rng, (HEIGHT, WIDTH))
    if kind == 'clutter':
        _clutter(rng, img)
    elif kind == 'barcodes':
        _barcodes(rng, img)
    return img


def marker_corners(distance: float, angle: float, rng) -> np.ndarray:
    """Image corners (4 x 2, clockwise from the texture's top-left) of the marker at
    ``distance`` m, turned ``angle`` rad, at a random place where it fits in the frame
    and a random roll of up to 10 deg (the print's, the robot's tilt)."""
    s = MARKER_SIZE / 2
    local = np.array([[-s, -s, 0], [s, -s, 0], [s, s, 0], [-s, s, 0]])
    roll = math.radians(rng.uniform(-10, 10))
    cr, sr = math.cos(roll), math.sin(roll)
    local = local @ np.array([[cr, sr, 0], [-sr, cr, 0], [0, 0, 1]])
    ca, sa = math.cos(angle), math.sin(angle)
    turned = local @ np.array([[ca, 0, sa], [0, 1, 0], [-sa, 0, ca]])
    for _ in range(50):
        x = rng.uniform(-0.8, 0.8) * distance * WIDTH / (2 * FX)
        y = rng.uniform(-0.7, 0.7) * distance * HEIGHT / (2 * FX)
        p = turned + [x, y, distance]
        uv = np.stack([FX * p[:, 0] / p[:, 2] + WIDTH / 2, FX * p[:, 1] / p[:, 2] + HEIGHT / 2], 1)
        if (uv.min(0) > 8).all() and uv[:, 0].max() < WIDTH - 8 and uv[:, 1].max() < HEIGHT - 8:
            return uv.astype(np.float32)
    return uv.astype(np.float32)


def paste_marker(img: np.ndarray, tex: np.ndarray, corners: np.ndarray, ink: float, paper: float,
                 supersample: int = 3) -> None:
    """Renders the texture (0 ink, 255 paper) onto the float image ``img`` at ``corners``,
    its levels mapped to ``ink`` and ``paper``, area-sampled (in place)."""
    x0, y0 = np.floor(corners.min(0)).astype(int) - 2
    x1, y1 = np.ceil(corners.max(0)).astype(int) + 2
    x0, y0 = max(x0, 0), max(y0, 0)
    x1, y1 = min(x1, img.shape[1]), min(y1, img.shape[0])
    th, tw = tex.shape
    src = np.float32([[-0.5, -0.5], [tw - 0.5, -0.5], [tw - 0.5, th - 0.5], [-0.5, th - 0.5]])
    k = supersample
    dst = (corners - [x0, y0] + 0.5) * k - 0.5
    h = cv2.getPerspectiveTransform(src, dst.astype(np.float32))
    size = ((x1 - x0) * k, (y1 - y0) * k)
    levels = ink + (paper - ink) * tex.astype(np.float32) / 255.0
    big = cv2.warpPerspective(levels, h, size, flags=cv2.INTER_LINEAR, borderValue=0)
    mask = cv2.warpPerspective(np.ones_like(levels), h, size, flags=cv2.INTER_LINEAR, borderValue=0)
    big = cv2.resize(big, (x1 - x0, y1 - y0), interpolation=cv2.INTER_AREA)
    mask = cv2.resize(mask, (x1 - x0, y1 - y0), interpolation=cv2.INTER_AREA)
    region = img[y0:y1, x0:x1]
    region[:] = region * (1 - mask) + big


def _finish(rng, img, condition: str) -> np.ndarray:
    """Optics, sensor and compression of ``condition`` on the float frame -> uint8 grey."""
    sigma = rng.uniform(0.5, 1.5) if condition == 'blur' else rng.uniform(0.3, 0.5)
    img = cv2.GaussianBlur(img, (0, 0), sigma)
    if condition == 'gradient':
        img = _gradient(rng, img)
    noise = rng.uniform(5, 12) if condition == 'noise' else 1.5
    img = img + rng.normal(0, noise, img.shape).astype(np.float32)
    out = np.clip(np.round(img), 0, 255).astype(np.uint8)
    if condition == 'jpeg':
        q = int(rng.integers(15, 45))
        ok, buf = cv2.imencode('.jpg', out, [cv2.IMWRITE_JPEG_QUALITY, q])
        out = cv2.imdecode(buf, cv2.IMREAD_GRAYSCALE)
    return out


def marker_frame(rng, tex: Texture, condition: str, distance: float, angle_deg: float) -> Frame:
    """One frame of ``tex`` at ``distance`` m and ``angle_deg`` under ``condition``."""
    kind = condition if condition in ('clutter', 'barcodes') else 'plain'
    img = background(rng, kind)
    corners = marker_corners(distance, math.radians(angle_deg) * rng.choice([-1, 1]), rng)
    if condition == 'low contrast':     # dark grey ink on mid grey paper: no pixel <= 50
        ink, paper = rng.uniform(85, 110), rng.uniform(145, 170)
        img = np.clip(img, 120, 200)
    else:
        ink, paper = rng.uniform(15, 45), rng.uniform(195, 240)
    image = tex.image
    if condition == 'inverted':     # light modules on dark paper
        image = 255 - image
    paste_marker(img, image, corners, ink, paper)
    return Frame(_finish(rng, img, condition), condition, tex.text, tex.name, distance,
                 angle_deg, corners)


def empty_frame(rng, kind: str) -> Frame:
    """A frame without a marker over the background ``kind`` (EMPTY_BACKGROUNDS)."""
    img = background(rng, 'plain' if kind == 'gradient' else kind)
    return Frame(_finish(rng, img, 'gradient' if kind == 'gradient' else 'clean'),
                 'empty ' + kind, None)


def frames(per_condition: int, per_background: int, seed: int = 1) -> List[Frame]:
    """The benchmark's frames: ``per_condition`` with a marker for every condition class
    (textures, distances 1-4 m and angles 0-60 deg taken in turn), then
    ``per_background`` without one for every background."""
    rng = np.random.default_rng(seed)
    texs = textures()
    out = []
    cells: List[Tuple[float, int]] = [(d, a) for d in DISTANCES for a in ANGLES]
    for ci, condition in enumerate(CONDITIONS):
        for i in range(per_condition):
            tex = texs[(i + 3 * ci) % len(texs)]
            d, a = cells[(11 * i + 3 * ci) % len(cells)]
            out.append(marker_frame(rng, tex, condition, d, a))
    for kind in EMPTY_BACKGROUNDS:
        for _ in range(per_background):
            out.append(empty_frame(rng, kind))
    return out
