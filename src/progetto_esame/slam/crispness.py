"""The metric scale of a finished trajectory, from how crisp its scans' end points lie.

Loop edges join poses a metre or two apart, so they hardly see the trajectory's scale:
a trajectory 0.5 % too short closes its loops as well as the true one. Its scale comes
from the filter's steps, and a scan matcher that sees only to ``maxUrange`` biases them:
with the report's 6 m, the shared logs' loop-closed trajectories came out 0.4-0.7 %
off the reference in scale, with gmapping's 80 m within 0.2 % (docs/slam.md,
session 21). The beams beyond ``maxUrange`` see each wall from many poses at many
ranges; at the right scale their end points fall on the fewest cells."""
from typing import Sequence, Tuple

import numpy as np


def endpoint_cells(poses: np.ndarray, points: Sequence[np.ndarray],
                   resolution: float) -> float:
    """How many distinct cells of side ``resolution`` (m) the end points ``points[k]``
    (base frame, (M, 2)) of the scans at ``poses`` (N, 3) fall in, averaged over the
    lattice and the lattice shifted by half a cell (a wall along a cell boundary
    would otherwise count double or single by where it lies): fewer is crisper."""
    world = []
    for (x, y, th), p in zip(np.asarray(poses, float), points):
        if len(p) == 0:
            continue
        c, s = np.cos(th), np.sin(th)
        world.append(np.asarray(p, float) @ np.array([[c, s], [-s, c]]) + (x, y))
    if not world:
        return 0.0
    w = np.concatenate(world) / resolution
    counts = []
    for shift in (0.0, 0.5):
        k = np.floor(w + shift).astype(np.int64)
        counts.append(np.unique(k[:, 0] * 4000037 + k[:, 1]).size)
    return float(np.mean(counts))


def scale_trajectory(poses: np.ndarray, scale: float) -> np.ndarray:
    """``poses`` (N, 3) with every position's offset from the first pose times ``scale``
    (headings kept): each step's translation scaled, the start where it was."""
    out = np.array(poses, float)
    out[:, :2] = out[0, :2] + scale * (out[:, :2] - out[0, :2])
    return out


def crisp_scale(poses: np.ndarray, points: Sequence[np.ndarray], resolution: float = 0.05,
                span: float = 0.02, step: float = 0.0025) -> Tuple[float, np.ndarray]:
    """The scale (``scale_trajectory``) within 1 +- ``span`` at which the end points of
    the scans at ``poses`` fall on the fewest cells (``endpoint_cells``), refined by a
    parabola through the best grid step and its neighbours; and the (scale, cells)
    grid it was read from. A count that does not rise on both sides of its minimum
    (the scale is not seen, or lies beyond the span) gives 1.0."""
    grid = 1.0 + np.arange(-span, span + step / 2, step)
    cells = np.array([endpoint_cells(scale_trajectory(poses, s), points, resolution)
                      for s in grid], float)
    table = np.column_stack([grid, cells])
    k = int(cells.argmin())                 # the first minimum: cells[k - 1] > cells[k]
    if k == 0 or k == len(grid) - 1 or cells[k + 1] == cells[k]:
        return 1.0, table
    lo, hi = max(k - 2, 0), min(k + 3, len(grid))
    a, b, _ = np.polyfit(grid[lo:hi] - grid[k], cells[lo:hi], 2)
    if a <= 0:
        return float(grid[k]), table
    return float(grid[k] + np.clip(-b / (2 * a), -step, step)), table

