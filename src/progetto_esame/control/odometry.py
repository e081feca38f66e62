"""Wheel odometry of the differential-drive robot (the report's "Odometry" section).

From the change of the two wheel angles between two encoder readings the robot's
linear and angular velocity are

    v_k = rho (dphi_R + dphi_L) / (2 dt),     omega_k = rho (dphi_R - dphi_L) / (D dt)

with rho the wheel radius and D the wheel separation (the report prints
rho / (2 D) for omega, which holds for D = half the separation; the URDF's D is the
full separation, 0.24 m). The pose is then integrated exactly along the arc when
omega_k != 0 and with second-order Runge-Kutta otherwise (:func:`integrate_pose`).

The displacement over an interval depends only on the angle differences, not on
dt, so an encoder reading that is skipped (bad stamp, NaN, missing joint, dropped
message) loses nothing: the next good reading's differences contain it.
:class:`DiffDriveOdometry` relies on this to stay robust to bad input without
ever jumping.
"""
import math
from dataclasses import dataclass
from typing import List, Optional, Tuple

from ..common.geometry import wrap_angle

__all__ = ['unicycle_from_wheels', 'integrate_pose', 'DiffDriveOdometry',
           'OdometryUpdate', 'VelocityWindow', 'pose_covariance', 'twist_covariance']

# |omega dt| below this (rad) counts as "omega = 0": RK2 is then exact to ~1e-24 m
OMEGA_DT_EPS = 1e-9



def unicycle_from_wheels(dphi_l: float, dphi_r: float, dt: float, rho: float,
                         wheel_separation: float) -> Tuple[float, float]:
    """(v m/s, omega rad/s) of the robot from the wheel angle changes (rad) over dt (s)."""
    v = rho * (dphi_r + dphi_l) / (2.0 * dt)
    omega = rho * (dphi_r - dphi_l) / (wheel_separation * dt)
    return v, omega


def integrate_pose(x: float, y: float, theta: float, v: float, omega: float,
                   dt: float) -> Tuple[float, float, float]:
    """Pose after moving at constant (v, omega) for dt: exact arc, or RK2 when omega = 0.

    The arc is the report's x += v/omega (sin(theta + omega dt) - sin(theta)),
    y -= v/omega (cos(theta + omega dt) - cos(theta)), written with the identity
    sin(a + b) - sin(a) = 2 cos(a + b/2) sin(b/2) so that it stays accurate for
    small omega dt. The heading is returned unwrapped (theta + omega dt).
    """
    dth = omega * dt
    if abs(dth) > OMEGA_DT_EPS:
        mid = theta + 0.5 * dth
        chord = 2.0 * v / omega * math.sin(0.5 * dth)
        return x + chord * math.cos(mid), y + chord * math.sin(mid), theta + dth
    mid = theta + 0.5 * dth                     # second-order Runge-Kutta (midpoint)
    return x + v * math.cos(mid) * dt, y + v * math.sin(mid) * dt, theta + dth


@dataclass
class OdometryUpdate:
    """What one encoder reading did: ``ok`` (integrated) or why it was skipped."""
    ok: bool
    reason: str = ''          # '' | 'first' | 'duplicate' | 'not finite' | 'out of order' |
    #                           'dt zero' | 'clock reset' | 'implausible' | 'wrapped'
    dt: float = 0.0
    wrapped: bool = False     # an encoder wrap (2 pi) was undone in this reading


class DiffDriveOdometry:
    """Integrates wheel encoder readings into the pose (x, y, yaw) of base_link.

    Feed it every reading with :meth:`update`; it keeps the pose in the frame
    of the start pose given (the world frame in this project), the velocity of the
    last interval, and the distance and rotation travelled (for the covariance).

    Bad readings are skipped without touching the encoder reference, so their
    motion is counted by the next good reading:
      * not finite angles or stamp;
      * a stamp equal to the previous one (dt = 0; with equal angles it is just a
        duplicate) or older than it (out of order);
      * a stamp older by more than ``reset_after`` s: the clock was reset (a new
        simulation), so the encoders are re-anchored and the pose kept;
      * a change implying a wheel faster than ``max_wheel_speed`` rad/s: if removing
        whole turns (an encoder that wraps at +-pi) makes it plausible it is used,
        otherwise the encoders are re-anchored (an encoder reset) and the pose kept.
    """

    def __init__(self, rho: float, wheel_separation: float, x0: float = 0.0,
                 y0: float = 0.0, yaw0: float = 0.0, max_wheel_speed: float = 50.0,
                 reset_after: float = 1.0):
        if not (rho > 0 and wheel_separation > 0):
            raise ValueError('rho (%r) and wheel_separation (%r) must be > 0'
                             % (rho, wheel_separation))
        self.rho = float(rho)
        self.wheel_separation = float(wheel_separation)
        self.max_wheel_speed = float(max_wheel_speed)
        self.reset_after = float(reset_after)
        self.x, self.y, self.theta = float(x0), float(y0), float(yaw0)   # theta unwrapped
        self.v = 0.0
        self.omega = 0.0
        self.distance = 0.0       # |path length| travelled (m)
        self.rotation = 0.0       # |heading change| accumulated (rad)
        self.arc = 0.0            # signed path length (m): for velocity windows
        self.t: Optional[float] = None
        self._phi: Optional[Tuple[float, float]] = None

    @property
    def yaw(self) -> float:
        """Heading wrapped to [-pi, pi)."""
        return wrap_angle(self.theta)

    def pose(self) -> Tuple[float, float, float]:
        """(x, y, yaw) with yaw wrapped."""
        return self.x, self.y, self.yaw

    def _unwrap(self, d: float, dt: float) -> Optional[float]:
        lim = self.max_wheel_speed * dt
        if abs(d) <= lim:
            return d
        d2 = d - 2.0 * math.pi * round(d / (2.0 * math.pi))
        return d2 if abs(d2) <= lim else None

    def update(self, t: float, phi_l: float, phi_r: float) -> OdometryUpdate:
        """Integrates the reading (stamp t s, wheel angles rad) since the previous good one."""
        if not (math.isfinite(t) and math.isfinite(phi_l) and math.isfinite(phi_r)):
            return OdometryUpdate(False, 'not finite')
        if self.t is None:
            self.t, self._phi = t, (phi_l, phi_r)
            return OdometryUpdate(False, 'first')
        dt = t - self.t
        if dt <= 0.0:
            if dt < -self.reset_after:
                self.t, self._phi = t, (phi_l, phi_r)
                self.v = self.omega = 0.0
                return OdometryUpdate(False, 'clock reset', dt)
            if dt == 0.0:
                same = (phi_l, phi_r) == self._phi
                return OdometryUpdate(False, 'duplicate' if same else 'dt zero', dt)
            return OdometryUpdate(False, 'out of order', dt)
        raw_l, raw_r = phi_l - self._phi[0], phi_r - self._phi[1]
        d_l, d_r = self._unwrap(raw_l, dt), self._unwrap(raw_r, dt)
        if d_l is None or d_r is None:
            self.t, self._phi = t, (phi_l, phi_r)
            self.v = self.omega = 0.0
            return OdometryUpdate(False, 'implausible', dt)
        wrapped = d_l != raw_l or d_r != raw_r
        self.t, self._phi = t, (phi_l, phi_r)
        v, omega = unicycle_from_wheels(d_l, d_r, dt, self.rho, self.wheel_separation)
        self.x, self.y, self.theta = integrate_pose(self.x, self.y, self.theta, v, omega, dt)
        self.v, self.omega = v, omega
        self.arc += v * dt
        self.distance += abs(v) * dt
        self.rotation += abs(omega) * dt
        return OdometryUpdate(True, 'wrapped' if wrapped else '', dt, wrapped)


class VelocityWindow:
    """Mean (v, omega) between two calls: the odometry's velocity at a lower publish rate.

    The per-reading velocity at 1000 Hz carries the physics' jitter; the mean over
    the publish period is exact for the distance and rotation actually travelled.
    """

    def __init__(self):
        self._last: Optional[Tuple[float, float, float]] = None

    def mean(self, odo: DiffDriveOdometry) -> Tuple[float, float]:
        """(v, omega) averaged since the previous call; the last interval's on the first."""
        now = (odo.t, odo.arc, odo.theta)
        last, self._last = self._last, now
        if last is None or odo.t is None or now[0] - last[0] <= 0.0:
            return odo.v, odo.omega
        dt = now[0] - last[0]
        return (now[1] - last[1]) / dt, (now[2] - last[2]) / dt


def pose_covariance(distance: float, rotation: float, var_xy0: float = 1e-6,
                    var_xy_per_m: float = 1e-5, var_yaw0: float = 1e-6,
                    var_yaw_per_m: float = 1e-4, var_yaw_per_rad: float = 1e-4,
                    var_fixed: float = 1e-9) -> List[float]:
    """Row-major 6x6 pose covariance (x y z roll pitch yaw) of a random-walk odometry model.

    The x, y and yaw variances grow linearly with the distance travelled (m) and
    the rotation accumulated (rad); z, roll and pitch are fixed by the planar
    motion (``var_fixed``). All entries are finite.
    """
    var_xy = var_xy0 + var_xy_per_m * distance
    var_yaw = var_yaw0 + var_yaw_per_m * distance + var_yaw_per_rad * rotation
    cov = [0.0] * 36
    for i, var in enumerate((var_xy, var_xy, var_fixed, var_fixed, var_fixed, var_yaw)):
        cov[7 * i] = var
    return cov


def twist_covariance(var_v: float = 1e-6, var_omega: float = 1e-5,
                     var_fixed: float = 1e-9) -> List[float]:
    """Row-major 6x6 twist covariance (child frame): v_x and omega_z, the rest fixed."""
    cov = [0.0] * 36
    for i, var in enumerate((var_v, var_fixed, var_fixed, var_fixed, var_fixed, var_omega)):
        cov[7 * i] = var
    return cov
