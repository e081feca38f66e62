"""Trajectory-tracking control of the unicycle (the report's "Control" section).

The tracking error of the robot pose (x, y, theta) with respect to the reference
(x_d, y_d, theta_d), in the robot frame, is

    e1 =  cos(theta) (x_d - x) + sin(theta) (y_d - y)
    e2 = -sin(theta) (x_d - x) + cos(theta) (y_d - y)
    e3 = theta_d - theta

and the nonlinear law of De Luca, Oriolo and Vendittelli (2001) drives it to zero:

    v     = v_d cos(e3) + k1 e1
    omega = omega_d + k2 v_d sin(e3)/e3 e2 + k3 e3
    k1 = k3 = 2 xi sqrt(omega_d^2 + b v_d^2),  k2 = b

(:func:`dlov_control`). The reference comes from the planner's desired acceleration
(progetto_esame/planner_msg), integrated by :class:`ReferenceGenerator` as
docs/interfaces.md fixes it: ``stay_still`` holds the reference at the robot,
``theta_acc`` turns in place, otherwise (acc_x, acc_y) in the world frame is
integrated into the desired velocity and position, the desired heading is the
direction of the desired velocity and omega_d = (ydd xd_dot - xdd yd_dot) /
(xd_dot^2 + yd_dot^2) (the report's denominator x_d^2 + y_d^2 is a typo).

Feasibility, added to the report's law because the outputs saturate at v_max and
omega_max (a robot cannot catch up with a reference that runs at its own top speed):
  * the reference's speed is capped at ``v_ref_max`` and its heading rate at
    ``omega_ref_max``, both a margin below the output limits, which leaves the
    feedback room to remove errors;
  * the reference's tangential acceleration is capped at ``a_ref_max`` and its
    heading acceleration at ``alpha_ref_max`` (also theta_acc), below the command
    slew limits, so the robot can follow it without lag;
  * the commanded (v, omega) change at most ``a_max``, ``alpha_max`` per second, so
    the wheels never slip on a command step (a step of 2 rad/s makes the simulated
    wheels slip ~1 mm);
  * if the robot still falls behind (blocked, pushed) by more than ``max_lag`` m or
    ``max_lag_yaw`` rad, the reference is slowed down (its time is scaled by a factor
    going from 1 at the lag limit to 0 at twice it) so it waits for the robot.
The outputs are finally clipped to |v| <= v_max and |omega| <= omega_max, so the
wheel speeds never exceed (v_max + D omega_max / 2) / rho.
"""
import functools
import math
from dataclasses import dataclass, field
from typing import Optional, Tuple

from progetto_esame.common.geometry import wrap_angle
from progetto_esame.common.robot_model import RobotModel, load_robot_model
from progetto_esame.control.odometry import integrate_pose


@functools.lru_cache(maxsize=1)
def _urdf() -> RobotModel:
    """The package's robot model (read once): rho and D default to its values."""
    return load_robot_model()

__all__ = ['ControlParams', 'tracking_error', 'dlov_gains', 'dlov_control', 'wheel_speeds',
           'max_wheel_speed', 'ReferenceGenerator', 'TrackingController', 'ControlOutput',
           'STAY', 'TURN', 'ACCEL']

STAY, TURN, ACCEL = 'stay', 'turn', 'accel'


@dataclass
class ControlParams:
    """Gains and limits; defaults are the report's (rho, D from the URDF)."""
    rho: float = field(default_factory=lambda: _urdf().wheel_radius)   # m (URDF: 0.033)
    wheel_separation: float = field(default_factory=lambda: _urdf().wheel_separation)  # D, m
    v_max: float = 0.066            # m/s
    omega_max: float = 0.275        # rad/s
    xi: float = 0.7                 # damping of the gains, in (0, 1)
    b: float = 10.0                 # k2 = b (1/m^2)
    v_ref_max: float = 0.0594       # reference speed cap (m/s): 0.9 v_max
    omega_ref_max: float = 0.2475   # reference heading-rate cap (rad/s): 0.9 omega_max
    a_ref_max: float = 0.4          # reference tangential acceleration cap (m/s^2)
    alpha_ref_max: float = 2.5      # reference heading acceleration cap (rad/s^2)
    tau_heading: float = 0.1        # s: the reference heading joins V's direction at this pace
    tau_omega_ff: float = 0.05      # s: low-pass of V's turning rate (the planner's 40 Hz steps)
    a_max: float = 0.5              # slew limit of the commanded v (m/s^2)
    alpha_max: float = 3.0          # slew limit of the commanded omega (rad/s^2)
    max_slew_dt: float = 0.05       # s: even after a long interval a command changes at most
    #                                 a_max, alpha_max times this (it is applied as a step)
    stay_still_ramp: bool = False   # True: stay_still ramps the wheels down at the slew
    #                                 limits (~0.13 s) instead of stopping them at once
    max_lag: float = 0.03           # m: beyond this position error the reference waits
    max_lag_yaw: float = 0.35       # rad: the same for the heading error
    max_dt: float = 0.5             # s: longer control intervals are shortened (= odom_timeout:
    #                                 beyond it the node stops the robot anyway)

    def check(self):
        """Raises ValueError naming the first parameter that makes no sense."""
        for name in ('rho', 'wheel_separation', 'v_max', 'omega_max', 'b', 'a_ref_max',
                     'alpha_ref_max', 'tau_heading', 'tau_omega_ff', 'a_max', 'alpha_max',
                     'max_slew_dt', 'max_lag',
                     'max_lag_yaw', 'max_dt'):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError('%s = %r must be finite and > 0' % (name, v))
        if not 0.0 < self.xi <= 1.0:
            raise ValueError('xi = %r must be in (0, 1]' % self.xi)
        if not 0.0 < self.v_ref_max <= self.v_max:
            raise ValueError('v_ref_max = %r must be in (0, v_max = %r]'
                             % (self.v_ref_max, self.v_max))
        if not 0.0 < self.omega_ref_max <= self.omega_max:
            raise ValueError('omega_ref_max = %r must be in (0, omega_max = %r]'
                             % (self.omega_ref_max, self.omega_max))
        return self


def tracking_error(pose: Tuple[float, float, float],
                   ref: Tuple[float, float, float]) -> Tuple[float, float, float]:
    """(e1, e2, e3): the reference pose seen from the robot frame; e3 wrapped to [-pi, pi)."""
    x, y, th = pose
    dx, dy = ref[0] - x, ref[1] - y
    c, s = math.cos(th), math.sin(th)
    return c * dx + s * dy, -s * dx + c * dy, wrap_angle(ref[2] - th)


def dlov_gains(v_d: float, omega_d: float, xi: float, b: float) -> Tuple[float, float, float]:
    """(k1, k2, k3) of the law: k1 = k3 = 2 xi sqrt(omega_d^2 + b v_d^2), k2 = b."""
    k = 2.0 * xi * math.sqrt(omega_d * omega_d + b * v_d * v_d)
    return k, b, k


def dlov_control(e: Tuple[float, float, float], v_d: float, omega_d: float, xi: float,
                 b: float) -> Tuple[float, float]:
    """Unsaturated (v, omega) of the De Luca-Oriolo-Vendittelli tracking law."""
    e1, e2, e3 = e
    k1, k2, k3 = dlov_gains(v_d, omega_d, xi, b)
    sinc = math.sin(e3) / e3 if abs(e3) > 1e-9 else 1.0
    u1 = -k1 * e1
    u2 = -k2 * v_d * sinc * e2 - k3 * e3
    return v_d * math.cos(e3) - u1, omega_d - u2


def wheel_speeds(v: float, omega: float, rho: float,
                 wheel_separation: float) -> Tuple[float, float]:
    """(omega_L, omega_R) in rad/s: (2 v -+ D omega) / (2 rho)."""
    return ((2.0 * v - wheel_separation * omega) / (2.0 * rho),
            (2.0 * v + wheel_separation * omega) / (2.0 * rho))


def max_wheel_speed(p: ControlParams) -> float:
    """The largest wheel speed (rad/s) the saturated outputs can ask for."""
    return (p.v_max + 0.5 * p.wheel_separation * p.omega_max) / p.rho


def _clip(v, lo, hi):
    return lo if v < lo else hi if v > hi else v


def _wrap_ccw(a):
    """``a`` wrapped to (-pi, pi]: a half turn is counter-clockwise."""
    a = wrap_angle(a)
    return math.pi if a <= -math.pi + 1e-12 else a


@dataclass
class ReferenceState:
    """The reference: the contract's desired velocity vector (vx, vy) and the unicycle
    that follows it: pose (theta unwrapped), speed v >= 0, heading rate omega."""
    x: float = 0.0
    y: float = 0.0
    theta: float = 0.0
    v: float = 0.0
    omega: float = 0.0
    vx: float = 0.0
    vy: float = 0.0
    omega_ff: float = 0.0       # V's turning rate, low-passed (rad/s)

    def pose(self) -> Tuple[float, float, float]:
        return self.x, self.y, wrap_angle(self.theta)


class ReferenceGenerator:
    """Integrates the planner's commands into a feasible reference (pose, v_d, omega_d).

    The desired velocity vector V = (xd_dot, yd_dot) is the contract's: the planner's
    acceleration integrated, its norm saturated at v_ref_max. Its direction turns at
    (ydd xd_dot - xdd yd_dot) / (xd_dot^2 + yd_dot^2). The reference is a unicycle
    whose heading follows the direction of V and whose speed is V's component along
    that heading, within the robot's means: heading rate <= omega_ref_max, heading
    acceleration <= alpha_ref_max, speed in [0, v_ref_max] changing <= a_ref_max.
    Its heading rate is V's turning rate (feed-forward, capped, low-passed with
    tau_omega_ff: the planner's force comes in 40 Hz steps) plus a correction of
    the heading error phi, sign(phi) min(|phi| / tau_heading, sqrt(2 alpha_ref_max
    |phi|)): linear near the direction, and braking in time (no overshoot) after a
    jump of V's direction. So a smooth V is followed exactly, and a force pointing
    behind brakes the reference to 0 and turns it in place (counter-clockwise when
    exactly behind) until V is ahead.
    """

    def __init__(self, params: ControlParams):
        self.p = params
        self.s = ReferenceState()

    def hold(self, pose: Tuple[float, float, float], v: float = 0.0) -> None:
        """Puts the reference at ``pose`` with speed ``v`` (default at rest) along it."""
        self.s = ReferenceState(pose[0], pose[1], pose[2], v, 0.0,
                                v * math.cos(pose[2]), v * math.sin(pose[2]))

    def step_accel(self, acc_x: float, acc_y: float, dt: float) -> None:
        """Advances dt with the world-frame acceleration (m/s^2) of the planner."""
        p, s = self.p, self.s
        had_dir = s.vx != 0.0 or s.vy != 0.0
        old = math.atan2(s.vy, s.vx)
        s.vx += acc_x * dt
        s.vy += acc_y * dt
        n = math.hypot(s.vx, s.vy)
        if n > p.v_ref_max:
            s.vx, s.vy, n = s.vx * p.v_ref_max / n, s.vy * p.v_ref_max / n, p.v_ref_max
        target, ang = 0.0, s.theta
        if n > 0.0:
            ang = math.atan2(s.vy, s.vx)
            raw = _wrap_ccw(ang - old) / dt if had_dir else 0.0
            raw = _clip(raw, -p.omega_ref_max, p.omega_ref_max)
            ff = s.omega_ff + min(1.0, dt / p.tau_omega_ff) * (raw - s.omega_ff)
            s.omega_ff = ff
            phi = _wrap_ccw(ang - (s.theta + ff * dt))
            corr = min(abs(phi) / p.tau_heading, math.sqrt(2.0 * p.alpha_ref_max * abs(phi)))
            target = ff + math.copysign(corr, phi)
        omega = _clip(target, s.omega - p.alpha_ref_max * dt, s.omega + p.alpha_ref_max * dt)
        s.omega = _clip(omega, -p.omega_ref_max, p.omega_ref_max)
        along = n * math.cos(ang - (s.theta + s.omega * dt))
        speed = _clip(along, s.v - p.a_ref_max * dt, s.v + p.a_ref_max * dt)
        s.v = _clip(speed, 0.0, p.v_ref_max)

    def step_turn(self, theta_acc: float, dt: float) -> None:
        """Advances dt turning in place: theta_acc (rad/s^2, capped at alpha_ref_max)
        integrated into omega_d; the desired velocity is zero."""
        p, s = self.p, self.s
        s.v = s.vx = s.vy = s.omega_ff = 0.0
        acc = _clip(theta_acc, -p.alpha_ref_max, p.alpha_ref_max)
        s.omega = _clip(s.omega + acc * dt, -p.omega_ref_max, p.omega_ref_max)

    def advance(self, dt: float) -> None:
        """Moves the reference pose along (v, omega) for dt (after a step_* call)."""
        s = self.s
        s.x, s.y, s.theta = integrate_pose(s.x, s.y, s.theta, s.v, s.omega, dt)


@dataclass
class ControlOutput:
    """One control step: commands, and what they came from (for evaluation and plots)."""
    v: float = 0.0                  # commanded linear velocity (m/s)
    omega: float = 0.0              # commanded angular velocity (rad/s)
    wheel_left: float = 0.0         # rad/s
    wheel_right: float = 0.0        # rad/s
    error: Tuple[float, float, float] = (0.0, 0.0, 0.0)   # e1, e2 (m), e3 (rad)
    ref: Tuple[float, float, float] = (0.0, 0.0, 0.0)     # x_d, y_d, theta_d
    v_d: float = 0.0                # feed-forward speed used (m/s)
    omega_d: float = 0.0            # feed-forward heading rate used (rad/s)
    mode: str = STAY
    saturated: bool = False         # the law asked for more than v_max / omega_max
    time_scale: float = 1.0         # < 1 when the reference waits for the robot


class TrackingController:
    """The control node's logic without ROS: planner command in, wheel speeds out.

    Call :meth:`set_command` with each planner message and :meth:`update` with each
    odometry pose (the control runs at the odometry's rate, stamps in seconds).
    Until the first command, and whenever :meth:`halt` is called (stale planner, no
    odometry), it behaves as ``stay_still``.
    """

    def __init__(self, params: Optional[ControlParams] = None):
        self.p = (params or ControlParams()).check()
        self.ref = ReferenceGenerator(self.p)
        self.mode = STAY
        self.acc = (0.0, 0.0)
        self.theta_acc = 0.0
        self.t: Optional[float] = None
        self._cmd = (0.0, 0.0)       # last commanded (v, omega), for the slew limits
        self._held = False           # reference not yet placed at the robot
        self._scale = 1.0            # reference time scale of the interval being run

    def set_command(self, acc_x: float, acc_y: float, theta_acc: float, stay_still: bool):
        """Takes a planner message; returns False (and changes nothing) if it is not finite."""
        if not all(math.isfinite(v) for v in (acc_x, acc_y, theta_acc)):
            return False
        if stay_still:
            mode = STAY
        elif theta_acc != 0.0:
            mode = TURN
        else:
            mode = ACCEL
        if mode == STAY and self.mode != STAY:
            self._held = False
            if not self.p.stay_still_ramp:
                self._cmd = (0.0, 0.0)
        self.mode = mode
        self.acc = (float(acc_x), float(acc_y))
        self.theta_acc = float(theta_acc)
        return True

    def halt(self, soft: bool = False) -> None:
        """Stops and holds the reference at the robot (as ``stay_still``).

        ``soft``: the commands ramp down to zero at the slew limits (a_max, alpha_max:
        at most ~0.13 s) instead of at once; a stop at once from full speed makes
        the simulated wheels slip (up to ~0.1 deg of odometry yaw error).
        """
        cmd = self._cmd
        self.set_command(0.0, 0.0, 0.0, True)
        self._cmd = cmd if soft else (0.0, 0.0)

    def update(self, t: float, pose: Tuple[float, float, float]) -> ControlOutput:
        """One control step at time t (s) with the robot pose (x, y, yaw): the commands.

        The reference pose is first moved to t with the velocities chosen at the
        previous step; then its velocities for the coming interval (assumed as long as
        the last one) are integrated from the planner's command and used as the law's
        feed-forward, so that the commands applied from t on match the reference's
        motion from t on (no one-step lag of the feed-forward).
        """
        p = self.p
        dt = 0.0 if self.t is None else t - self.t
        if self.t is None or dt > 0.0:
            self.t = t
        dt = _clip(dt, 0.0, p.max_dt)
        if self.mode == STAY or not self._held:
            self.ref.hold(pose)
            self._held = True
            self._scale = 1.0
        elif dt > 0.0:
            self.ref.advance(dt * self._scale)
        slew = min(dt, p.max_slew_dt)
        if self.mode == STAY:
            v, omega = self._cmd            # non-zero only while ramping down
            if dt > 0.0:
                v = _clip(0.0, v - p.a_max * slew, v + p.a_max * slew)
                omega = _clip(0.0, omega - p.alpha_max * slew, omega + p.alpha_max * slew)
            self._cmd = (v, omega)
            wl, wr = wheel_speeds(v, omega, p.rho, p.wheel_separation)
            return ControlOutput(v, omega, wl, wr, ref=self.ref.s.pose(), mode=STAY)

        # slow the reference down when the robot lags behind it
        e = tracking_error(pose, self.ref.s.pose())
        lag = max(math.hypot(e[0], e[1]) / p.max_lag, abs(e[2]) / p.max_lag_yaw)
        scale = _clip(2.0 - lag, 0.0, 1.0)
        if dt > 0.0:
            if self.mode == TURN:
                self.ref.step_turn(self.theta_acc, dt * scale)
            else:
                self.ref.step_accel(self.acc[0], self.acc[1], dt * scale)
        self._scale = scale
        s = self.ref.s
        v_d, omega_d = s.v * scale, s.omega * scale
        v, omega = dlov_control(e, v_d, omega_d, p.xi, p.b)
        saturated = abs(v) > p.v_max or abs(omega) > p.omega_max
        v = _clip(v, -p.v_max, p.v_max)
        omega = _clip(omega, -p.omega_max, p.omega_max)
        if dt > 0.0:
            v = _clip(v, self._cmd[0] - p.a_max * slew, self._cmd[0] + p.a_max * slew)
            omega = _clip(omega, self._cmd[1] - p.alpha_max * slew,
                          self._cmd[1] + p.alpha_max * slew)
        else:
            v, omega = self._cmd
        self._cmd = (v, omega)
        wl, wr = wheel_speeds(v, omega, p.rho, p.wheel_separation)
        return ControlOutput(v, omega, wl, wr, e, s.pose(), v_d, omega_d, self.mode,
                             saturated, scale)
