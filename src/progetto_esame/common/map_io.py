"""Occupancy grid maps in map_server's file format: a PGM image and a yaml description.

What ``rosrun map_server map_saver`` writes, and ``map_server`` reads back:

* ``NAME.pgm``: binary PGM (``P5``), one byte a cell, the grid's top row (largest y)
  first, i.e. the OccupancyGrid's rows flipped. A cell 0..25 (free) is 254, >= 65
  (occupied) is 0, anything else (unknown -1, or uncertain) is 205.
* ``NAME.yaml``: ``image`` (the pgm's file name, relative to the yaml),
  ``resolution`` (m/cell), ``origin`` [x, y, yaw] of the lower-left cell,
  ``negate: 0``, ``occupied_thresh: 0.65``, ``free_thresh: 0.196``.

Both files are written atomically (a temporary file in the same folder, flushed and
renamed over the target), so a reader never sees half a map and an interrupted save
leaves the previous map intact. :func:`load_map` reads the pair back as map_server's
"trinary" mode does (occupancy p = (255 - value) / 255 against the thresholds), and
:func:`save_map_with_fallback` tries other folders when the first is not writable.
"""
import math
import os
import tempfile
from dataclasses import dataclass
from typing import List, Optional, Sequence, Tuple

import numpy as np
import yaml

__all__ = ['MapData', 'grid_to_pgm', 'save_map', 'load_map', 'save_map_with_fallback',
           'MapFileError', 'FREE', 'OCCUPIED', 'UNKNOWN']

FREE, OCCUPIED, UNKNOWN = 254, 0, 205
FREE_MAX = 25          # map_saver's threshold_free: 0..25 % is free
OCCUPIED_MIN = 65      # map_saver's threshold_occupied: >= 65 % is occupied
OCCUPIED_THRESH = 0.65
FREE_THRESH = 0.196


class MapFileError(ValueError):
    """A map file is missing or malformed; the message names the file and the problem."""


@dataclass
class MapData:
    """An occupancy grid as in nav_msgs/OccupancyGrid: ``data`` (rows = y, cols = x,
    int8, -1 unknown, 0..100 occupancy %), resolution (m/cell), origin (x, y, yaw) of
    the lower-left corner of cell (0, 0)."""
    data: np.ndarray
    resolution: float
    origin: Tuple[float, float, float]

    @property
    def width(self) -> int:
        return int(self.data.shape[1])

    @property
    def height(self) -> int:
        return int(self.data.shape[0])


def grid_to_pgm(data: np.ndarray) -> np.ndarray:
    """map_saver's image of an occupancy grid: 254 / 0 / 205, rows flipped (uint8)."""
    d = np.asarray(data).astype(np.int16)
    img = np.full(d.shape, UNKNOWN, dtype=np.uint8)
    img[(d >= 0) & (d <= FREE_MAX)] = FREE
    img[d >= OCCUPIED_MIN] = OCCUPIED
    return img[::-1]


def _atomic_write(path: str, payload: bytes) -> None:
    folder = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(dir=folder, prefix='.' + os.path.basename(path) + '.',
                               suffix='.tmp')
    try:
        with os.fdopen(fd, 'wb') as f:
            f.write(payload)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def save_map(folder: str, name: str, grid: MapData) -> Tuple[str, str]:
    """Writes ``folder/name.pgm`` and ``folder/name.yaml``; returns their paths.

    Raises OSError when the folder cannot be created or written."""
    data = np.asarray(grid.data)
    if data.ndim != 2 or data.size == 0:
        raise ValueError('map data must be a non-empty 2-D grid, got shape %s' % (data.shape,))
    if not (grid.resolution > 0 and math.isfinite(grid.resolution)):
        raise ValueError('map resolution must be a positive number, got %r' % grid.resolution)
    os.makedirs(folder, exist_ok=True)
    pgm_path = os.path.join(folder, name + '.pgm')
    yaml_path = os.path.join(folder, name + '.yaml')
    img = grid_to_pgm(data)
    header = ('P5\n# CREATOR: progetto_esame map_io %.3f m/pix\n%d %d\n255\n'
              % (grid.resolution, img.shape[1], img.shape[0])).encode('ascii')
    _atomic_write(pgm_path, header + img.tobytes())
    ox, oy, oyaw = (float(v) for v in grid.origin)
    text = ('image: %s\nresolution: %f\norigin: [%f, %f, %f]\nnegate: 0\n'
            'occupied_thresh: %g\nfree_thresh: %g\n\n'
            % (os.path.basename(pgm_path), grid.resolution, ox, oy, oyaw,
               OCCUPIED_THRESH, FREE_THRESH))
    _atomic_write(yaml_path, text.encode('ascii'))
    return pgm_path, yaml_path


def save_map_with_fallback(folders: Sequence[str], name: str,
                           grid: MapData) -> Tuple[Optional[str], List[str]]:
    """Tries each folder in turn; returns (yaml path or None, one error line per failure)."""
    errors = []
    for folder in folders:
        if not folder:
            continue
        try:
            return save_map(folder, name, grid)[1], errors
        except OSError as e:
            errors.append('cannot write the map into %s: %s' % (folder, e.strerror or e))
    return None, errors


def _read_pgm(path: str) -> np.ndarray:
    with open(path, 'rb') as f:
        raw = f.read()
    tokens, pos = [], 0
    while len(tokens) < 4:
        while pos < len(raw) and raw[pos:pos + 1].isspace():
            pos += 1
        if raw[pos:pos + 1] == b'#':
            while pos < len(raw) and raw[pos:pos + 1] not in (b'\n', b'\r'):
                pos += 1
            continue
        start = pos
        while pos < len(raw) and not raw[pos:pos + 1].isspace():
            pos += 1
        if start == pos:
            raise MapFileError('%s: truncated PGM header' % path)
        tokens.append(raw[start:pos])
    if tokens[0] != b'P5':
        raise MapFileError('%s: not a binary PGM (P5), magic %r' % (path, tokens[0]))
    try:
        w, h, maxval = (int(t) for t in tokens[1:])
    except ValueError:
        raise MapFileError('%s: bad PGM header %r' % (path, tokens))
    if maxval != 255:
        raise MapFileError('%s: only 8-bit PGM is supported, maxval %d' % (path, maxval))
    pos += 1                       # the single whitespace after maxval
    body = raw[pos:pos + w * h]
    if len(body) != w * h:
        raise MapFileError('%s: %d bytes of image data, expected %d x %d' % (path, len(body), w, h))
    return np.frombuffer(body, dtype=np.uint8).reshape(h, w)


def load_map(yaml_path: str) -> MapData:
    """Reads a map_server yaml + image pair into an occupancy grid (trinary mode:
    100 occupied, 0 free, -1 unknown), rows in OccupancyGrid order (bottom first)."""
    try:
        with open(yaml_path) as f:
            meta = yaml.safe_load(f)
    except OSError as e:
        raise MapFileError('%s: cannot be read: %s' % (yaml_path, e.strerror))
    if not isinstance(meta, dict):
        raise MapFileError('%s: not a map yaml' % yaml_path)
    for key in ('image', 'resolution', 'origin'):
        if key not in meta:
            raise MapFileError('%s: missing %r' % (yaml_path, key))
    image = meta['image']
    if not os.path.isabs(image):
        image = os.path.join(os.path.dirname(os.path.abspath(yaml_path)), image)
    img = _read_pgm(image)
    occ_t = float(meta.get('occupied_thresh', OCCUPIED_THRESH))
    free_t = float(meta.get('free_thresh', FREE_THRESH))
    p = img.astype(float) / 255.0 if int(meta.get('negate', 0)) else (255.0 - img) / 255.0
    data = np.full(img.shape, -1, dtype=np.int8)
    data[p > occ_t] = 100
    data[p < free_t] = 0
    origin = tuple(float(v) for v in meta['origin'])
    if len(origin) != 3:
        raise MapFileError('%s: origin must be [x, y, yaw]' % yaml_path)
    return MapData(data[::-1].copy(), float(meta['resolution']), origin)
