"""The QR detector the ``opencv`` node runs: :class:`QRDetector` chains the image stages
(:mod:`.stages`) and the module grid (:mod:`.module_grid`) over regions of interest;
:class:`LatestFrame` is the node's one-slot mailbox and :func:`parse_stages` reads its
``stages`` parameter. Nothing here imports rospy.
"""
import threading
from dataclasses import dataclass
from typing import List, Sequence

import numpy as np

from progetto_esame.common.params import ParamError, require_int, require_number

from .module_grid import fit_module_grid, module_image, read_modules, refit_module_grid
from .stages import (
    REPORT_THRESHOLD,
    ImageFormatError,
    Symbol,
    binarize,
    candidate_regions,
    grey_image,
    marker_outline,
    marker_quad,
    percentile_u8,
    rectify,
    zbar_decode,
    zoom_region,
    zxing_decode,
)

__all__ = ['STAGES', 'DEFAULT_STAGES', 'QRDetector', 'QRParams', 'LatestFrame', 'parse_stages',
           'ImageFormatError', 'Symbol', 'REPORT_THRESHOLD']

STAGES = ('zxing', 'zoom', 'binary', 'grid', 'rectified', 'grey', 'upscaled')
# the node's default: zxing-cpp on the whole frame, then on the regions it did not read
# zxing-cpp on the region enlarged and the module grid (bench/bench_qr.py: binary,
# rectified, upscaled and grey after them decode no frame more)
DEFAULT_STAGES = ('zxing', 'zoom', 'grid')


def _symbols(decoded, stage, offset=(0, 0), to_region=None) -> List[Symbol]:
    """:class:`Symbol` records from pyzbar's (or (text, corners) pairs), outlines moved
    to frame pixels."""
    out = []
    for d in decoded:
        if not hasattr(d, 'polygon'):     # zxing_decode's (text, corners)
            pts = np.array(d[1], dtype=float).reshape(-1, 2)
            if to_region is not None and len(pts):
                pts = to_region(pts)
            pts = pts + np.asarray(offset, dtype=float)
            out.append(Symbol(d[0], tuple((int(round(x)), int(round(y))) for x, y in pts), stage))
            continue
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
        self.stage_errors = 0           # stages that raised on a region (and were skipped)
        self._sized_regions = 0         # regions of a marker's size the last frame had
        self._located = None            # outlines zxing-cpp located, not decoded (or None)
        self._large_regions = 0         # ... and larger than a marker (merged dark areas)
        self.last_stage_error = ''

    def detect(self, image: np.ndarray, encoding: str = 'rgb8') -> List[Symbol]:
        """Every QR symbol decoded in ``image`` (sensor_msgs ``encoding``).

        Raises :class:`ImageFormatError` for an image it cannot use."""
        return self.detect_grey(grey_image(image, encoding))

    def detect_grey(self, grey: np.ndarray) -> List[Symbol]:
        """Like :meth:`detect`, from the 8-bit grey image."""
        found: List[Symbol] = []
        stages = self.stages
        self._sized_regions = self._large_regions = 0
        self._located = None
        if 'zxing' in stages:
            self._located = []      # symbols zxing-cpp found but could not decode
            found = self._guarded('zxing', lambda: [Symbol(t, c, 'zxing')
                                                    for t, c in zxing_decode(
                                                        grey, try_downscale=False,
                                                        try_invert=_WHOLE_INVERT,
                                                        located=self._located)]) or []
            stages = tuple(x for x in stages if x != 'zxing')
            if found or not stages:     # zxing reads every symbol it finds in the frame
                return found
        binary = binarize(grey, self.threshold)
        too_dark = binary.size - _count_nonzero(binary) > self.max_dark_fraction * binary.size
        if self.roi and not too_dark:
            found = found + self._regions(grey, binary, stages, found)
            # a light-on-dark symbol's dark paper is a dark area at least its size: with
            # no region of a marker's size, only one larger (the paper merged into a
            # poster, a dark panel) can hold it; a frame with no dark pixel at all has
            # no dark paper and skips the pass (foreign frames seeds 1, 3,
            # 5: 97 such passes read nothing, 0.3-4 ms each, 21-41 ms a seed; the 56
            # left read 1, a light-on-dark symbol in clutter merged into one box)
            if (not found and 'zoom' in stages and self._sized_regions == 0
                    and self._large_regions > 0):
                found = self._inverted_frame(grey)
            return found
        if not found:
            for stage in stages:
                if stage in _WHOLE_FRAME:
                    got = self._guarded(stage, lambda: _symbols(
                        zbar_decode(binary if stage == 'binary' else grey), stage))
                    if got:
                        return got
        if too_dark and not found and 'zoom' in stages:
            found = self._inverted_frame(grey)
        if too_dark or found:    # no useful regions in a frame this dark
            return found
        return self._regions(grey, binary, [s for s in stages if s in _REGIONAL])

    def _inverted_frame(self, grey) -> List[Symbol]:
        """zxing-cpp's inverted pass on the whole frame (the zoom stage's, for a frame
        without a region of a marker's size, or too dark for regions): a light-on-dark
        symbol's dark paper may have merged into a larger dark area (a poster, a dark
        panel), where no region holds it; the zxing stage's whole-frame pass is
        dark-on-light only."""
        return self._guarded('zoom', lambda: [
            Symbol(t, c, 'zoom') for t, c in zxing_decode(
                255 - grey, try_downscale=False, try_invert=False)]) or []

    def _guarded(self, stage, fn):
        """``fn()``, or None (counted, the reason kept) when it raises: one stage failing
        on one frame never raises through the detector."""
        try:
            return fn()
        except Exception as e:
            self.stage_errors += 1
            self.last_stage_error = '%s stage: %s: %s' % (stage, type(e).__name__, e)
            return None

    def _regions(self, grey, binary, stages, known=()) -> List[Symbol]:
        """Tries ``stages`` in order on each candidate region (not on the ``known``
        symbols' regions); keeps the first success. Only regions of a marker's size
        (:data:`_REGION_SIDE_PX`) are tried, the module grid on at most
        :data:`_GRID_REGIONS` of them (the ones with most dark cells): a cluttered
        frame costs little more than a plain one."""
        found: List[Symbol] = []
        self._sized_regions = self._large_regions = 0
        if not stages:
            return found
        h, w = binary.shape
        centres = [k.centre for k in known]
        grids = zooms = 0
        for x0, y0, x1, y1 in candidate_regions(binary, max_regions=self.max_regions,
                                                max_merged=_MERGED_MAX_PX):
            if any(x0 <= cx <= x1 and y0 <= cy <= y1 for cx, cy in centres):
                continue
            side = max(x1 - x0, y1 - y0)
            self._large_regions += side > _REGION_SIDE_PX[1]
            if not _REGION_SIDE_PX[0] <= side <= _REGION_SIDE_PX[1] and stages != ('binary',):
                continue
            self._sized_regions += 1
            region = binary[y0:y1, x0:x1]
            # dark modules on the frame's edge: the symbol is cut (the camera is too
            # close); only the cheap report stage tries it
            cut = ((y0 == 0 and not region[0].all()) or (y1 == h and not region[-1].all())
                   or (x0 == 0 and not region[:, 0].all())
                   or (x1 == w and not region[:, -1].all()))
            for stage in stages:
                if cut and stage in _REGIONAL:
                    continue
                if stage == 'grid':
                    if grids >= _GRID_REGIONS:
                        continue
                    grids += 1
                    # a near marker's region (large modules) where zxing-cpp located no
                    # symbol: not worth the grid's outline and correlation (~1 ms on a
                    # sheet of barcodes' label); it still counts as the frame's grid try
                    if (side > _GRID_LARGE_SIDE_PX and self._located is not None
                            and not self._near_symbol_located(grey, (x0, y0, x1, y1))):
                        continue
                elif stage == 'zoom':
                    if zooms >= _ZOOM_REGIONS:
                        continue
                    zooms += 1
                try:
                    got = self._stage(stage, grey[y0:y1, x0:x1], region)
                except Exception as e:   # one stage failing on one region: the next one tries
                    self.stage_errors += 1
                    self.last_stage_error = '%s stage: %s: %s' % (stage, type(e).__name__, e)
                    got = None
                if got:
                    found.extend(_symbols(got[0], stage, (x0, y0), got[1]))
                    break
        return found

    def _near_symbol_located(self, grey, box) -> bool:
        """Whether zxing-cpp located a symbol (decoded or not: its finder patterns and
        grid) in the region ``box`` (x0, y0, x1, y1) of a near marker's size: the
        whole-frame pass's failures there, else a pass on the region at half size (a
        near oblique marker's finder patterns are found there; on the foreign frames of
        seeds 1, 3, 5 and the simulator's every large region the grid decoded was
        located one way or the other, a sheet of barcodes' labels were not)."""
        import cv2
        x0, y0, x1, y1 = box
        for q in self._located:
            cx, cy = np.mean(q, axis=0)
            if x0 <= cx <= x1 and y0 <= cy <= y1:
                return True
        crop = grey[y0:y1, x0:x1]
        h2, w2 = crop.shape[0] // 2, crop.shape[1] // 2
        half = cv2.resize(crop[:2 * h2, :2 * w2], (w2, h2), interpolation=cv2.INTER_AREA)
        located = []
        decoded = self._guarded('grid', lambda: zxing_decode(
            half, try_downscale=False, try_invert=False, located=located))
        return bool(decoded or located)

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
        elif stage == 'zoom':
            up, f = zoom_region(grey, _ZOOM_MAX_PX, _ZOOM_PAD_PX)
            if f > 1.0:     # both polarities on the enlarged region
                decoded = zxing_decode(up, try_downscale=False)
            else:           # a large region: its modules are large, only a light-on-dark
                # symbol can be there unread (the whole-frame pass is dark-on-light only)
                decoded = zxing_decode(255 - up, try_downscale=False, try_invert=False)
            back = (lambda p: (p - _ZOOM_PAD_PX + 0.5) / f - 0.5)
        elif stage == 'grid':
            lo, hi = percentile_u8(grey, (2.0, 98.0))
            if hi - lo < _GRID_MIN_CONTRAST:
                return None     # no ink on paper there: a uniform dark patch, a shadow
            large = max(grey.shape) > _GRID_LARGE_SIDE_PX
            # a large region's outline and grid are found on a copy of at most
            # _GRID_WORK_PX a side (its modules are large), its modules read on the crop;
            # the copy bilinear (scale 0.5-1: 0.03 ms, an area resize 0.2 ms; the foreign
            # frames of seeds 1, 3, 5 decode the same, a half-size area copy lost one)
            f = min(1.0, _GRID_WORK_PX / float(max(grey.shape)))
            work = grey if f >= 1.0 else cv2.resize(grey, None, fx=f, fy=f,
                                                    interpolation=cv2.INTER_LINEAR)
            quad, paper = marker_outline(work, self.threshold)
            # a large region without a light paper's outline (its dark hull only) is
            # clutter: the grid read none on the foreign frames (seeds 1, 3), and a
            # cluttered empty frame's correlation there cost ~1.2 ms
            if large and not paper:
                return None
            grid = None if quad is None else fit_module_grid(
                work, quad, paper,
                min_correlation=_GRID_MIN_CORRELATION_LARGE if large else _GRID_MIN_CORRELATION)
            if grid is None or grid.function_error > _GRID_READ_MAX_ERROR:
                return None
            if f < 1.0:     # crop pixels -> work pixels -> modules
                fx, fy = work.shape[1] / grey.shape[1], work.shape[0] / grey.shape[0]
                grid.homography = grid.homography @ np.array(
                    [[fx, 0, 0.5 * fx - 0.5], [0, fy, 0.5 * fy - 0.5], [0, 0, 1]])
            ppm, quiet = 3, 4      # px per module, quiet-zone modules of the clean symbol
            dark = read_modules(grey, grid)
            decoded = zbar_decode(module_image(dark, ppm, quiet))
            # a second reading, the grid fitted on the whole symbol (a finer geometry):
            # for modules under _GRID_REFIT_MAX_PPM px only, where a fraction of a pixel
            # of misregistration is a fraction of a module
            if not decoded and grid.pixels_per_module() < _GRID_REFIT_MAX_PPM:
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
# zxing-cpp's downscaled tries (try_downscale) are off on the whole frame: on the foreign
# frames (seeds 1, 3: 232 of 432 decoded either way) and the simulator's (bench_qr.py
# --part sim, 3 a cell: 68 of 150 either way) they read no frame more, at 1.78 against
# 1.45 ms a frame. So are its inverted tries there: a second pass over every frame it
# reads nothing in (0.91 against 1.45 ms a frame); the zoom stage reads light-on-dark
# symbols on their regions (foreign frames seeds 1, 3: inverted 29 of 48 against
# zxing-cpp's 26 with its whole-frame inverted pass; every other class the same)
_WHOLE_INVERT = False
_REGIONAL = ('zoom', 'grid', 'rectified', 'upscaled')   # stages that need a region
# zoom: regions a frame tries (the ones with most dark cells; bench/bench_qr.py foreign
# frames, seeds 1 and 3: 1 region reads 32 of the 200 frames zxing-cpp misses whole, 2
# read 33, 8 read 35 at 5.7 ms on an empty cluttered frame), the enlarged side's bound
# (300 px: 2x up to 150 px regions; 800 px read no frame more at 2.8 ms on an empty frame
# against 1.2) and the border around it
_ZOOM_REGIONS = 2
_ZOOM_MAX_PX = 300
_ZOOM_PAD_PX = 8
_UPSCALED_MAX = 400                     # px, longer side of an upscaled region
_REGION_SIDE_PX = (16, 400)             # px, side of a region a marker can fill (4 m: ~40 px)
# clusters of dark cells are merged into one region (a symbol's modules split by its light
# ones) only while the union stays within what one marker spans: 256 px, a region of 400
# with its margin; clutter's fragments no longer snowball into one box over the frame
_MERGED_MAX_PX = 256
_GRID_REGIONS = 1                       # regions a frame's module-grid stage tries, at most
# grey levels between a region's 2nd and 98th percentiles below which the grid is not
# tried: the regions it decoded on the foreign frames (seeds 1, 3, 5) had 77-186, the
# low contrast class's markers (ink 85-110 on paper 145-170) have 35 or more; a dark
# patch under a light gradient (an empty frame) 6-16, its outline and correlation ~1 ms
_GRID_MIN_CONTRAST = 25
# function-pattern correlation below which the grid is not refined: on the foreign frames
# (bench/qr_frames.py, seed 3) the regions the grid decoded scored 0.56-0.90 (41), the
# regions of frames without a marker -0.03-0.48 (14); the unit tests' version 2 symbol at
# 1.4 px a module decodes from 0.48. 0.45 keeps every decode measured.
_GRID_MIN_CORRELATION = 0.45
# ... and for a region of more than _GRID_LARGE_SIDE_PX (a marker nearer than ~1.5 m,
# sharp): the simulator's 1 m, 45 deg frames decode at 0.91, the unit tests' 5 px a
# module symbols at 0.89-0.90; clutter's large regions are not refined
_GRID_LARGE_SIDE_PX = 150
_GRID_MIN_CORRELATION_LARGE = 0.8
# a region over this side (px) has its outline and grid found on a copy this size (a
# near marker: its modules stay over 4 px): the foreign frames (seeds 1, 3, 5) and the
# simulator's decode the same, a sheet of barcodes' worst empty frame 3.0 -> 2.7 ms
_GRID_WORK_PX = 200
# function-pattern modules read wrong above which the grid's modules are not read: the
# grids that decoded had 0-0.041 (foreign frames, seeds 1 and 3, 20 decodes) and 0.094
# (the unit test's QR_5 at 3.5 m, 45 deg), many that did not 0.07-0.115
_GRID_READ_MAX_ERROR = 0.1
# module side (px) from which a grid whose first reading did not decode is not refitted
# and read again: the second reading decoded 3 frames of the foreign frames' seeds 1, 3,
# 5, at 0.99-1.32 px a module; at 2.2-2.6 px (blurred markers at 1.5-2 m) it decoded
# none of 4, for 5-8 ms each
_GRID_REFIT_MAX_PPM = 2.0


def _count_nonzero(img: np.ndarray) -> int:
    """Non-zero pixels of a single-channel image (cv2.countNonZero: a tenth of numpy's
    count of a comparison on a 1280 x 720 frame)."""
    import cv2
    return int(cv2.countNonZero(img))


class LatestFrame:
    """A one-slot mailbox: ``put`` replaces what is there (counting it as dropped),
    ``take`` waits for and removes the newest item (the node never queues frames)."""

    def __init__(self) -> None:
        self._cond = threading.Condition()
        self._item = None
        self.received = 0
        self.dropped = 0

    def put(self, item) -> None:
        """Stores ``item`` as the newest, dropping an older one not yet taken."""
        with self._cond:
            if self._item is not None:
                self.dropped += 1
            self._item = item
            self.received += 1
            self._cond.notify()

    def take(self, timeout=None):
        """The newest item, waiting up to ``timeout`` s (None: forever); None on timeout."""
        with self._cond:
            if self._item is None:
                self._cond.wait(timeout)
            item, self._item = self._item, None
            return item


def parse_stages(value) -> tuple:
    """The ``stages`` parameter as a tuple of names: a list, or a string separated by
    commas or spaces."""
    if isinstance(value, str):
        value = value.replace(',', ' ').split()
    return tuple(str(v).strip() for v in value)


@dataclass
class QRParams:
    """The ``opencv`` node's parameters (defaults: the report's threshold 50 and the
    default stages); :meth:`validate` names a bad one, its value and what is allowed."""
    threshold: int = REPORT_THRESHOLD       # grey level of the report's binarisation
    stages: object = DEFAULT_STAGES        # list, or a string separated by commas/spaces
    roi: bool = True                       # regions of interest (False: whole frames)
    pose_topic: str = '/my_robot/odom'     # read once per new marker, for the log line
    pose_timeout: float = 0.5              # wall s to wait for that pose
    stats_period: float = 60.0             # wall s between throughput log lines; 0 never

    def validate(self) -> 'QRParams':
        """ParamError for a value the detector cannot run with; ``stages`` as a tuple."""
        require_int(self, 'threshold', 0, 255)
        try:
            stages = parse_stages(self.stages)
        except TypeError:
            raise ParamError('stages must be a list of names, got %r' % (self.stages,))
        bad = [x for x in stages if x not in STAGES]
        if bad or not stages:
            raise ParamError('stages must be a non-empty list of %s, got %r'
                             % (', '.join(STAGES), self.stages))
        self.stages = stages
        require_number(self, 'pose_timeout', 0.0, lo_open=True)
        require_number(self, 'stats_period', 0.0)
        return self
