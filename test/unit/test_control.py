"""Tracking control: the law, the reference integrator, the closed loop on a unicycle."""
import math

import pytest

from progetto_esame.common.geometry import wrap_angle
from progetto_esame.control.odometry import integrate_pose, unicycle_from_wheels
from progetto_esame.control.tracking import (
    ACCEL,
    STAY,
    TURN,
    ControlParams,
    ReferenceGenerator,
    TrackingController,
    dlov_control,
    dlov_gains,
    max_wheel_speed,
    tracking_error,
    wheel_speeds,
)

P = ControlParams()
DT = 0.01


def test_tracking_error_in_the_robot_frame():
    # reference 1 m ahead-left of a robot heading +y
    e = tracking_error((1.0, 1.0, math.pi / 2), (0.5, 2.0, math.pi / 2 + 0.1))
    assert e == pytest.approx((1.0, 0.5, 0.1))
    assert tracking_error((0, 0, 3.1), (0, 0, -3.1))[2] == pytest.approx(2 * math.pi - 6.2)


def test_gains_are_the_reports():
    k1, k2, k3 = dlov_gains(0.066, 0.275, 0.7, 10.0)
    assert k1 == k3 == pytest.approx(2 * 0.7 * math.sqrt(0.275 ** 2 + 10 * 0.066 ** 2))
    assert k2 == 10.0


def test_law_is_feedforward_at_zero_error_and_corrects_errors():
    assert dlov_control((0, 0, 0), 0.05, 0.1, 0.7, 10) == pytest.approx((0.05, 0.1))
    v, w = dlov_control((0.01, 0, 0), 0.05, 0.0, 0.7, 10)     # reference ahead: faster
    assert v > 0.05 and w == 0.0
    v, w = dlov_control((0, 0.01, 0), 0.05, 0.0, 0.7, 10)     # reference to the left: turn left
    assert w > 0
    v, w = dlov_control((0, 0, 0.1), 0.05, 0.0, 0.7, 10)      # heading behind: turn left, slower
    assert w > 0 and v < 0.05


def test_wheel_speeds_invert_the_odometry_kinematics():
    wl, wr = wheel_speeds(0.05, -0.2, P.rho, P.wheel_separation)
    assert unicycle_from_wheels(wl, wr, 1.0, P.rho, P.wheel_separation) == pytest.approx((0.05, -0.2))
    assert max_wheel_speed(P) == pytest.approx(3.0)
    assert max(abs(w) for w in wheel_speeds(P.v_max, P.omega_max, P.rho,
                                              P.wheel_separation)) == pytest.approx(3.0)


def test_params_are_checked():
    for bad in (dict(v_max=0.0), dict(xi=1.5), dict(v_ref_max=0.1), dict(omega_ref_max=0.3),
                dict(b=float('nan'))):
        with pytest.raises(ValueError):
            ControlParams(**bad).check()


# ------------------------------------------------------------------ reference
def test_reference_speeds_up_at_a_ref_max_to_v_ref_max_in_a_straight_line():
    ref = ReferenceGenerator(P)
    ref.hold((1.0, 2.0, 0.3))
    speeds = []
    for _ in range(100):
        ref.step_accel(20.0 * math.cos(0.3), 20.0 * math.sin(0.3), DT)   # k_a-sized force
        ref.advance(DT)
        speeds.append(ref.s.v)
    assert speeds[0] == pytest.approx(P.a_ref_max * DT)
    assert max(speeds) == pytest.approx(P.v_ref_max)
    assert ref.s.theta == pytest.approx(0.3) and ref.s.omega == 0.0
    d = math.hypot(ref.s.x - 1.0, ref.s.y - 2.0)
    assert math.atan2(ref.s.y - 2.0, ref.s.x - 1.0) == pytest.approx(0.3)
    assert d < P.v_ref_max * 1.0


def test_reference_omega_d_is_the_contract_formula():
    """Unsaturated: omega_d = (ydd xd_dot - xdd yd_dot) / (xd_dot^2 + yd_dot^2), v_d = |xd_dot|,
    heading along the velocity (after the first 0.5 s, in which omega_d ramps up at
    alpha_ref_max and the heading joins the velocity's direction)."""
    ref = ReferenceGenerator(P)
    ref.hold((0.0, 0.0, 0.0), v=0.04)
    xd, yd = 0.04, 0.0
    for k in range(300):
        ax, ay = 0.001, 0.002                    # gentle, well below every cap
        ref.step_accel(ax, ay, DT)
        formula = (ay * xd - ax * yd) / (xd * xd + yd * yd)
        xd, yd = xd + ax * DT, yd + ay * DT      # the contract's velocity vector
        if k >= 50:
            assert ref.s.omega == pytest.approx(formula, rel=2e-2)
            assert ref.s.v == pytest.approx(math.hypot(xd, yd), rel=1e-5)
            assert wrap_angle(ref.s.theta + ref.s.omega * DT - math.atan2(yd, xd)) == \
                pytest.approx(0.0, abs=1e-5)
        assert abs(ref.s.omega) <= 0.06
        ref.advance(DT)


def test_reference_turns_at_most_omega_ref_max_and_brakes_for_a_force_behind():
    ref = ReferenceGenerator(P)
    ref.hold((0.0, 0.0, 0.0), v=P.v_ref_max)
    omegas, speeds = [], []
    for _ in range(2000):                        # force towards -x: the reference turns round
        ref.step_accel(-20.0, 0.0, DT)
        ref.advance(DT)
        omegas.append(ref.s.omega)
        speeds.append(ref.s.v)
    assert max(abs(w) for w in omegas) <= P.omega_ref_max + 1e-12
    assert max(abs(b - a) for a, b in zip(omegas, omegas[1:])) <= P.alpha_ref_max * DT + 1e-12
    assert min(speeds) == 0.0                    # braked to a stop, then turned in place
    assert omegas[200] == pytest.approx(P.omega_ref_max)     # counter-clockwise tie-break
    assert wrap_angle(ref.s.theta - math.pi) == pytest.approx(0.0, abs=1e-6)
    assert ref.s.v == pytest.approx(P.v_ref_max)             # and goes on towards -x
    overshoot = max(ref_theta - math.pi for ref_theta in np_cumsum(omegas, DT))
    assert overshoot < 1e-3                                  # it braked in time


def test_turn_in_place_integrates_theta_acc():
    ref = ReferenceGenerator(P)
    ref.hold((3.0, 4.0, 1.0), v=0.05)
    for k in range(100):
        ref.step_turn(-0.5, DT)
        ref.advance(DT)
        assert ref.s.v == 0.0
        assert ref.s.omega == pytest.approx(max(-0.5 * DT * (k + 1), -P.omega_ref_max))
    assert (ref.s.x, ref.s.y) == (3.0, 4.0)
    assert ref.s.theta < 1.0 - 0.1


def np_cumsum(omegas, dt):
    total, out = 0.0, []
    for w in omegas:
        total += w * dt
        out.append(total)
    return out


def test_reference_heading_is_smooth_through_a_curvature_switch():
    """The model's curvature flips sign at once; the reference's omega_d ramps at alpha_ref_max."""
    ref = ReferenceGenerator(P)
    ref.hold((0.0, 0.0, 0.0), v=P.v_ref_max)
    cmd = figure8_command(P.v_ref_max, 0.35, 0.0)
    omegas = []
    for k in range(8000):
        ax, ay, _, _ = cmd(k * DT)
        ref.step_accel(ax, ay, DT)
        ref.advance(DT)
        omegas.append(ref.s.omega)
    steps = [abs(b - a) for a, b in zip(omegas, omegas[1:])]
    assert max(steps) <= P.alpha_ref_max * DT + 1e-12
    assert max(abs(w) for w in omegas) <= P.omega_ref_max
    lap = int(2 * math.pi * 0.35 / P.v_ref_max / DT)
    first, second = sorted(omegas[lap // 2:lap]), sorted(omegas[lap + lap // 2:2 * lap])
    assert first[len(first) // 2] == pytest.approx(P.v_ref_max / 0.35, rel=0.01)
    assert second[len(second) // 2] == pytest.approx(-P.v_ref_max / 0.35, rel=0.01)


# ---------------------------------------------------------------- closed loop
class Unicycle:
    """The robot as a kinematic unicycle driven by wheel speeds, integrated at 1 kHz."""

    def __init__(self, x, y, th):
        self.x, self.y, self.th = x, y, th

    def drive(self, wl, wr, dt, substeps=10):
        v, w = unicycle_from_wheels(wl, wr, 1.0, P.rho, P.wheel_separation)
        for _ in range(substeps):
            self.x, self.y, self.th = integrate_pose(self.x, self.y, self.th, v, w,
                                                     dt / substeps)

    def pose(self):
        return self.x, self.y, wrap_angle(self.th)


def run(ctl, robot, command, seconds, t0=0.0):
    """Closed loop; command(t) -> (acc_x, acc_y, theta_acc, stay_still). Returns outputs."""
    outs = []
    for k in range(int(round(seconds / DT))):
        t = t0 + k * DT
        ctl.set_command(*command(t))
        out = ctl.update(t, robot.pose())
        robot.drive(out.wheel_left, out.wheel_right, DT)
        outs.append(out)
    return outs


def circle_command(speed, radius, heading0):
    """A planner pushing along a circle: force on the model's heading plus its centripetal term."""
    def cmd(t):
        th = heading0 + speed / radius * t
        a_n = speed * speed / radius
        return (0.5 * math.cos(th) - a_n * math.sin(th),
                0.5 * math.sin(th) + a_n * math.cos(th), 0.0, False)
    return cmd


def figure8_command(speed, radius, heading0):
    """Two tangent circles, left then right, a full turn each (as scripted_planner.py)."""
    lap = 2.0 * math.pi * radius / speed
    state = {'t': 0.0, 'th': heading0}

    def cmd(t):
        k = (1.0 if (t % (2 * lap)) < lap else -1.0) / radius
        state['th'] += speed * k * (t - state['t'])
        state['t'] = t
        th = state['th']
        a_n = speed * speed * k
        return (0.5 * math.cos(th) - a_n * math.sin(th),
                0.5 * math.sin(th) + a_n * math.cos(th), 0.0, False)
    return cmd


def test_closed_loop_figure_eight_on_the_unicycle():
    ctl = TrackingController(P)
    robot = Unicycle(5.5, 1.5, math.pi / 2)
    outs = run(ctl, robot, figure8_command(P.v_ref_max, 0.35, math.pi / 2), 74.0)
    tail = outs[200:]
    assert max(math.hypot(o.error[0], o.error[1]) for o in tail) < 5e-4
    assert max(abs(o.error[2]) for o in tail) < math.radians(0.2)
    assert math.hypot(robot.x - 5.5, robot.y - 1.5) < 0.05            # the eight closes
    assert not any(o.saturated for o in outs)


@pytest.mark.parametrize('offset', [(0.0, 0.0, 0.0), (-0.02, 0.015, 0.15), (0.01, -0.02, -0.2)])
def test_closed_loop_converges_on_a_circle_from_an_offset(offset):
    ctl = TrackingController(P)
    robot = Unicycle(0.0, 0.0, 0.0)
    ctl.update(-DT, robot.pose())                  # reference placed at the robot
    robot.x, robot.y, robot.th = offset            # then the robot is displaced
    outs = run(ctl, robot, circle_command(P.v_ref_max, 0.5, 0.0), 60.0)
    tail = outs[-1000:]                             # the last 10 s
    pos = max(math.hypot(o.error[0], o.error[1]) for o in tail)
    yaw = max(abs(o.error[2]) for o in tail)
    assert pos < 1e-3 and yaw < math.radians(0.2)
    first = outs[0].error
    assert math.hypot(first[0], first[1]) >= 0.9 * math.hypot(offset[0], offset[1])
    assert all(o.mode == ACCEL for o in outs)
    assert sum(abs(o.omega_d) for o in tail) / len(tail) == pytest.approx(P.v_ref_max / 0.5,
                                                                         rel=0.02)
    for o in outs:
        assert abs(o.v) <= P.v_max + 1e-12 and abs(o.omega) <= P.omega_max + 1e-12
        assert max(abs(o.wheel_left), abs(o.wheel_right)) <= max_wheel_speed(P) + 1e-9


def test_closed_loop_straight_line_from_a_lateral_offset():
    ctl = TrackingController(P)
    robot = Unicycle(0.0, 0.0, 0.0)
    ctl.update(-DT, robot.pose())
    robot.y = 0.02
    outs = run(ctl, robot, lambda t: (1.0, 0.0, 0.0, False), 70.0)
    e = outs[-1].error
    assert abs(e[1]) < 5e-4 and abs(e[2]) < math.radians(0.1)
    assert robot.x == pytest.approx(P.v_ref_max * 70.0, abs=0.05)
    # the output never jumps more than the slew limits allow
    for a, b in zip(outs, outs[1:]):
        assert abs(b.v - a.v) <= P.a_max * DT + 1e-12
        assert abs(b.omega - a.omega) <= P.alpha_max * DT + 1e-12


def test_stay_still_stops_at_once_and_holds_the_reference_at_the_robot():
    ctl = TrackingController(P)
    robot = Unicycle(1.0, 1.0, 0.0)
    run(ctl, robot, lambda t: (1.0, 0.0, 0.0, False), 5.0)
    assert ctl.update(5.0, robot.pose()).v > 0.05
    outs = run(ctl, robot, lambda t: (1.0, 0.0, 0.0, True), 1.0, t0=5.01)
    assert all(o.mode == STAY and o.wheel_left == 0.0 and o.wheel_right == 0.0 for o in outs)
    assert outs[-1].ref == pytest.approx(robot.pose())
    # moving again starts from rest at the robot
    outs = run(ctl, robot, lambda t: (1.0, 0.0, 0.0, False), 0.1, t0=6.01)
    assert outs[0].v_d == pytest.approx(P.a_ref_max * DT)


def test_turn_in_place_rotates_without_moving():
    ctl = TrackingController(P)
    robot = Unicycle(2.0, 2.0, 0.0)
    outs = run(ctl, robot, lambda t: (0.0, 0.0, 1.0, False), 20.0)
    assert all(o.mode == TURN for o in outs)
    assert outs[-1].omega_d == pytest.approx(P.omega_ref_max)
    assert math.hypot(robot.x - 2.0, robot.y - 2.0) < 1e-6
    turned = robot.th
    assert turned == pytest.approx(P.omega_ref_max * (20.0 - P.omega_ref_max / 2.0), rel=0.02)


def test_reference_waits_for_a_blocked_robot():
    ctl = TrackingController(P)
    pose = (0.0, 0.0, 0.0)
    outs = []
    for k in range(3000):                      # the robot never moves
        ctl.set_command(1.0, 0.0, 0.0, False)
        outs.append(ctl.update(k * DT, pose))
    d = math.hypot(*outs[-1].ref[:2])
    assert P.max_lag < d <= 2 * P.max_lag + 1e-9
    assert outs[-1].time_scale < 0.5


def test_non_finite_commands_are_refused():
    ctl = TrackingController(P)
    assert ctl.set_command(1.0, 0.0, 0.0, False)
    assert not ctl.set_command(float('nan'), 0.0, 0.0, False)
    assert not ctl.set_command(0.0, 0.0, float('inf'), False)
    assert ctl.mode == ACCEL and ctl.acc == (1.0, 0.0)


def test_first_update_holds_the_reference_at_the_robot():
    ctl = TrackingController(P)
    ctl.set_command(1.0, 0.0, 0.0, False)
    out = ctl.update(10.0, (3.0, 4.0, 0.5))
    assert out.ref == pytest.approx((3.0, 4.0, 0.5)) and out.v == 0.0


def test_soft_halt_ramps_down_at_the_slew_limits():
    ctl = TrackingController(P)
    robot = Unicycle(0.0, 0.0, 0.0)
    run(ctl, robot, circle_command(P.v_ref_max, 0.3, 0.0), 10.0)
    ctl.halt(soft=True)
    outs = []
    for k in range(30):
        outs.append(ctl.update(10.0 + k * DT, robot.pose()))
        robot.drive(outs[-1].wheel_left, outs[-1].wheel_right, DT)
    assert outs[0].v == pytest.approx(P.v_ref_max - P.a_max * DT, abs=2e-3)
    assert all(o.mode == STAY for o in outs)
    for a, b in zip(outs, outs[1:]):
        assert 0.0 <= b.v <= a.v and abs(b.omega) <= abs(a.omega)
    stopped = next(k for k, o in enumerate(outs) if o.v == 0.0 and o.omega == 0.0)
    assert stopped * DT <= P.v_max / P.a_max + DT
    assert outs[-1].wheel_left == 0.0 and outs[-1].wheel_right == 0.0
    ctl.halt()                                   # a hard halt zeroes at once
    assert ctl.update(11.0, robot.pose()).v == 0.0


@pytest.mark.parametrize('gap', [0.135, 0.402])
def test_a_gap_in_the_odometry_does_not_leave_the_reference_behind(gap):
    """A gap between two odometry poses (readings dropped by the simulator under
    load; 0.135 and 0.402 s were seen): the reference advances by the whole gap, as
    the robot did with the held commands."""
    ctl = TrackingController(P)
    robot = Unicycle(0.0, 0.0, 0.0)
    outs = run(ctl, robot, lambda t: (1.0, 0.0, 0.0, False), 10.0)
    last = outs[-1]
    robot.drive(last.wheel_left, last.wheel_right, gap - DT)       # no update meanwhile
    out = ctl.update(10.0 - DT + gap, robot.pose())
    assert abs(out.error[0]) < 2e-4


def test_after_a_long_interval_commands_change_by_one_nominal_step():
    ctl = TrackingController(P)
    robot = Unicycle(0.0, 0.0, 0.0)
    outs = run(ctl, robot, lambda t: (1.0, 0.0, 0.0, False), 1.0)
    before = outs[-1]
    ctl.set_command(0.0, 0.0, 1.0, False)        # now turn: omega wants to jump
    out = ctl.update(1.0 - DT + 0.2, robot.pose())
    assert abs(out.v - before.v) <= P.a_max * P.max_slew_dt + 1e-12
    assert abs(out.omega - before.omega) <= P.alpha_max * P.max_slew_dt + 1e-12


def test_stay_still_ramp_option():
    p = ControlParams(stay_still_ramp=True)
    ctl = TrackingController(p)
    robot = Unicycle(0.0, 0.0, 0.0)
    run(ctl, robot, lambda t: (1.0, 0.0, 0.0, False), 3.0)
    outs = run(ctl, robot, lambda t: (0.0, 0.0, 0.0, True), 0.3, t0=3.0)
    assert outs[0].v == pytest.approx(P.v_ref_max - P.a_max * DT, abs=1e-3)
    assert outs[-1].v == 0.0 and all(o.mode == STAY for o in outs)
