"""Synthetic laser drives in a :class:`~progetto_esame.world.World`, for tests and demos.

Scans come from :meth:`World.raycast` (exact, optionally with Gaussian noise), from a
laser mounted like the robot's (0.1 m ahead of base_link, 360 beams over
[-3.14, 3.14], 0.15-4 m); the odometry is the true motion with systematic errors,
so a filter has something to correct. No simulator, no ROS.
"""
import math

import numpy as np

from .geometry import compose, wrap_angle

__all__ = ['LASER_ANGLES', 'LASER_X', 'laser_scan', 'drive']

LASER_ANGLES = np.linspace(-3.14, 3.14, 360)
LASER_X = 0.1                  # m ahead of base_link
LASER_HEIGHT = 0.15            # m: the plane the laser sees
RANGE_MIN, RANGE_MAX = 0.15, 4.0


def laser_scan(world, pose, noise=0.0, rng=None, angles=LASER_ANGLES):
    """Ranges (m, inf = no return) seen from base_link pose (x, y, theta)."""
    x, y, t = pose
    r = world.raycast(x + LASER_X * math.cos(t), y + LASER_X * math.sin(t),
                      np.asarray(angles) + t, RANGE_MAX, height=LASER_HEIGHT,
                      min_range=RANGE_MIN)
    if noise > 0:
        rng = rng or np.random.default_rng()
        hit = np.isfinite(r)
        r[hit] = np.clip(r[hit] + rng.normal(0.0, noise, int(hit.sum())), RANGE_MIN, RANGE_MAX)
    return r


def drive(world, waypoints, start=None, scale=(0.0, 0.0), drift=0.0, dt=0.1, v=0.25,
          w_max=0.8, noise=0.01, seed=0):
    """Drives through ``waypoints`` (turning on the spot first, then straight on).

    Yields (t, true pose, odometry pose, ranges) every ``dt`` s, starting with the
    start pose (default the world's). The odometry overestimates distances by
    ``scale[0]`` and turns by ``scale[1]`` (relative) and drifts ``drift`` rad per
    metre; scans get ``noise`` m of Gaussian noise."""
    rng = np.random.default_rng(seed)
    truth = np.array(start if start is not None else world.start, dtype=float)
    odom = truth.copy()
    t = 0.0
    yield t, truth.copy(), odom.copy(), laser_scan(world, truth, noise, rng)
    for gx, gy in waypoints:
        while True:
            dx, dy = gx - truth[0], gy - truth[1]
            dist = math.hypot(dx, dy)
            if dist < 0.05:
                break
            e = float(wrap_angle(math.atan2(dy, dx) - truth[2]))
            om = float(np.clip(2.0 * e, -w_max, w_max))
            vv = min(v, dist / dt) if abs(e) < 0.2 else 0.0
            truth = compose(truth, [vv * dt, 0.0, om * dt])
            odom = compose(odom, [vv * dt * (1 + scale[0]), 0.0,
                                  om * dt * (1 + scale[1]) + drift * vv * dt])
            t += dt
            yield t, truth.copy(), odom.copy(), laser_scan(world, truth, noise, rng)
