"""Synthetic laser drives in a :class:`~progetto_esame.common.world.World`, for tests and demos.

Scans come from :meth:`World.raycast` (exact, optionally with Gaussian noise), from a
laser mounted like the robot's (0.1 m ahead of base_link, 360 beams over
[-3.14, 3.14], 0.15-4 m); the odometry is the true motion with systematic errors,
so a filter has something to correct. No simulator, no ROS.
"""
import math

import numpy as np

from ..common.geometry import compose, wrap_angle

__all__ = ['LASER_ANGLES', 'LASER_X', 'RouteFollower', 'laser_scan', 'drive']

LASER_ANGLES = np.linspace(-3.14, 3.14, 360)
LASER_X = 0.1                  # m ahead of base_link
LASER_HEIGHT = 0.15            # m: the plane the laser sees
RANGE_MIN, RANGE_MAX = 0.15, 4.0


class RouteFollower:
    """Steers a unicycle through waypoints, then turns ``spin`` rad on the spot.

    Turns towards the next waypoint (omega = k_w * heading error, at most w_max),
    drives at v (slowing to slow_down * distance near it) once the heading error is
    below heading_tol, passes to the next within ``tolerance`` m. The scripted drives
    of the SLAM tests and benchmark use it."""

    def __init__(self, waypoints, v=0.2, w_max=0.6, k_w=2.0, tolerance=0.1, spin=0.0,
                 slow_down=0.5, heading_tol=0.2):
        self.goals = [tuple(map(float, g)) for g in waypoints]
        self.v, self.w_max, self.k_w = float(v), float(w_max), float(k_w)
        self.tolerance, self.slow_down = float(tolerance), float(slow_down)
        self.heading_tol = float(heading_tol)
        self.spin = float(spin)
        self.turned = 0.0
        self._prev = None

    @property
    def done(self):
        return not self.goals and self.turned >= self.spin

    def command(self, x, y, theta):
        """(v m/s, omega rad/s) for the pose (x, y, theta), or None when the route is done."""
        while self.goals:
            gx, gy = self.goals[0]
            dist = math.hypot(gx - x, gy - y)
            if dist < self.tolerance:
                self.goals.pop(0)
                continue
            e = float(wrap_angle(math.atan2(gy - y, gx - x) - theta))
            w = max(-self.w_max, min(self.w_max, self.k_w * e))
            v = min(self.v, self.slow_down * dist) if abs(e) < self.heading_tol else 0.0
            return v, w
        if self._prev is not None:
            self.turned += abs(float(wrap_angle(theta - self._prev)))
        self._prev = theta
        if self.turned >= self.spin:
            return None
        return 0.0, self.w_max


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
    route = RouteFollower(waypoints, v=v, w_max=w_max, tolerance=0.05, slow_down=1.0 / dt)
    while True:
        cmd = route.command(*truth)
        if cmd is None:
            return
        vv, om = cmd
        truth = compose(truth, [vv * dt, 0.0, om * dt])
        odom = compose(odom, [vv * dt * (1 + scale[0]), 0.0,
                              om * dt * (1 + scale[1]) + drift * vv * dt])
        t += dt
        yield t, truth.copy(), odom.copy(), laser_scan(world, truth, noise, rng)
