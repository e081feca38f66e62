"""Wheel odometry: kinematics, exact arc / RK2 integration, robustness to bad readings."""
import math

import numpy as np
import pytest

from progetto_esame.common.geometry import wrap_angle
from progetto_esame.control.odometry import (
    DiffDriveOdometry,
    VelocityWindow,
    integrate_pose,
    pose_covariance,
    twist_covariance,
    unicycle_from_wheels,
)

RHO, D = 0.033, 0.24


def feed(odo, t0, dt, n, wl, wr, phi0=(0.0, 0.0)):
    """Feeds n readings of constant wheel speeds (rad/s) every dt from t0; returns the angles."""
    phi = list(phi0)
    for k in range(1, n + 1):
        phi[0] += wl * dt
        phi[1] += wr * dt
        odo.update(t0 + k * dt, phi[0], phi[1])
    return phi


def test_unicycle_from_wheels():
    v, w = unicycle_from_wheels(0.2, 0.2, 0.1, RHO, D)
    assert v == pytest.approx(RHO * 2.0) and w == 0.0
    v, w = unicycle_from_wheels(-0.1, 0.1, 0.1, RHO, D)
    assert v == 0.0 and w == pytest.approx(2.0 * RHO / D)


def test_integrate_pose_is_the_reports_exact_arc():
    rng = np.random.default_rng(1)
    for _ in range(200):
        x, y, th = rng.uniform(-5, 5, 2).tolist() + [rng.uniform(-4, 4)]
        v, w, dt = rng.uniform(-0.1, 0.1), rng.uniform(-1, 1), rng.uniform(1e-4, 0.5)
        ex = x + v / w * (math.sin(th + w * dt) - math.sin(th))
        ey = y - v / w * (math.cos(th + w * dt) - math.cos(th))
        got = integrate_pose(x, y, th, v, w, dt)
        assert got == pytest.approx((ex, ey, th + w * dt), abs=1e-12)


def test_integrate_pose_rk2_when_omega_is_zero():
    x, y, th = integrate_pose(1.0, 2.0, 0.3, 0.05, 0.0, 2.0)
    assert (x, y, th) == pytest.approx((1.0 + 0.1 * math.cos(0.3), 2.0 + 0.1 * math.sin(0.3), 0.3))


def test_integrate_pose_continuous_at_small_omega():
    """At tiny omega dt the arc and RK2 agree (the arc formula does not lose precision)."""
    for w in (1e-12, 1e-8, 1e-6, 1e-3):
        dt, v, th = 0.001, 0.066, 1.0
        arc = integrate_pose(0.0, 0.0, th, v, w, dt)
        rk2 = (v * math.cos(th + w * dt / 2) * dt, v * math.sin(th + w * dt / 2) * dt, th + w * dt)
        assert arc == pytest.approx(rk2, abs=1e-17 + v * dt * (w * dt) ** 2)


def test_constant_wheel_speeds_give_the_exact_circle():
    """1000 Hz readings of constant speeds: the pose stays on the true circle (1e-12 m)."""
    wl, wr = 1.6, 2.4
    v = RHO * (wl + wr) / 2.0
    w = RHO * (wr - wl) / D
    x0, y0, th0 = 5.5, 1.5, math.pi / 2
    odo = DiffDriveOdometry(RHO, D, x0, y0, th0)
    odo.update(0.0, 0.0, 0.0)
    feed(odo, 0.0, 0.001, 20000, wl, wr)
    t = 20.0
    r = v / w
    cx, cy = x0 - r * math.sin(th0), y0 + r * math.cos(th0)
    ex, ey = cx + r * math.sin(th0 + w * t), cy - r * math.cos(th0 + w * t)
    assert (odo.x, odo.y) == pytest.approx((ex, ey), abs=1e-10)
    assert odo.theta == pytest.approx(th0 + w * t, abs=1e-10)
    assert odo.yaw == pytest.approx(wrap_angle(th0 + w * t), abs=1e-10)
    assert (odo.v, odo.omega) == pytest.approx((v, w))
    assert odo.distance == pytest.approx(v * t)
    assert odo.rotation == pytest.approx(w * t)


def test_equal_wheel_speeds_give_a_straight_line():
    odo = DiffDriveOdometry(RHO, D, 1.0, 1.0, 0.5)
    odo.update(0.0, 10.0, -3.0)
    feed(odo, 0.0, 0.001, 5000, 2.0, 2.0, phi0=(10.0, -3.0))
    d = RHO * 2.0 * 5.0
    assert (odo.x, odo.y, odo.theta) == pytest.approx(
        (1.0 + d * math.cos(0.5), 1.0 + d * math.sin(0.5), 0.5), abs=1e-12)


def test_spin_in_place_keeps_the_position():
    odo = DiffDriveOdometry(RHO, D, 2.0, 3.0, 0.0)
    odo.update(0.0, 0.0, 0.0)
    feed(odo, 0.0, 0.001, 10000, -1.0, 1.0)
    assert (odo.x, odo.y) == pytest.approx((2.0, 3.0), abs=1e-15)
    assert odo.theta == pytest.approx(2 * RHO / D * 10.0)


def reference_run():
    odo = DiffDriveOdometry(RHO, D)
    odo.update(0.0, 0.0, 0.0)
    feed(odo, 0.0, 0.001, 3000, 1.0, 2.0)
    return odo


def test_skipped_readings_lose_no_motion():
    """NaN, duplicates, dt = 0, out of order: skipped; the next reading carries their motion."""
    ref = reference_run()
    odo = DiffDriveOdometry(RHO, D)
    assert odo.update(0.0, 0.0, 0.0).reason == 'first'
    reasons = []
    for k in range(1, 3001):
        t, pl, pr = k * 0.001, k * 0.001, k * 0.002
        if k == 100:
            reasons.append(odo.update(t, float('nan'), pr).reason)
        elif k == 200:
            reasons.append(odo.update(float('inf'), pl, pr).reason)
        elif k == 300:
            odo.update(t, pl, pr)
            reasons.append(odo.update(t, pl, pr).reason)           # the same reading again
            reasons.append(odo.update(t, pl + 0.01, pr).reason)    # same stamp, new angles
        elif k == 400:
            reasons.append(odo.update(t - 0.05, 0.0, 0.0).reason)  # late reading
            odo.update(t, pl, pr)
        elif 500 <= k < 600:
            continue                                                # 0.1 s of dropped readings
        else:
            assert odo.update(t, pl, pr).ok
    assert reasons == ['not finite', 'not finite', 'duplicate', 'dt zero', 'out of order']
    assert (odo.x, odo.y, odo.theta) == pytest.approx((ref.x, ref.y, ref.theta), abs=1e-9)


def test_encoder_wrap_is_undone():
    """An encoder reporting angles wrapped to [-pi, pi) gives the same pose as a continuous one."""
    ref = DiffDriveOdometry(RHO, D)
    odo = DiffDriveOdometry(RHO, D)
    ref.update(0.0, 0.0, 0.0)
    odo.update(0.0, 0.0, 0.0)
    wrapped = 0
    for k in range(1, 4001):
        t, pl, pr = k * 0.001, k * 0.003, -k * 0.002 + 3.0 * k / 4000.0
        ref.update(t, pl, pr)
        wrapped += odo.update(t, wrap_angle(pl), wrap_angle(pr)).wrapped
    assert wrapped >= 2
    assert (odo.x, odo.y, odo.theta) == pytest.approx((ref.x, ref.y, ref.theta), abs=1e-9)


def test_implausible_jump_reanchors_without_moving():
    odo = DiffDriveOdometry(RHO, D, max_wheel_speed=50.0)
    odo.update(0.0, 0.0, 0.0)
    feed(odo, 0.0, 0.001, 1000, 2.0, 2.0)
    before = odo.pose()
    up = odo.update(1.001, 2.0 + 1.0, 2.0 + 1.0)     # 1 rad in 1 ms: 1000 rad/s
    assert not up.ok and up.reason == 'implausible'
    assert odo.pose() == before
    assert odo.update(1.002, 3.002, 3.002).ok          # continues from the new angles
    assert odo.x == pytest.approx(before[0] + RHO * 0.002, abs=1e-12)


def test_clock_reset_reanchors():
    odo = DiffDriveOdometry(RHO, D)
    odo.update(100.0, 0.0, 0.0)
    feed(odo, 100.0, 0.001, 100, 2.0, 2.0)
    x = odo.x
    assert odo.update(0.001, 50.0, 50.0).reason == 'clock reset'
    assert odo.x == x
    assert odo.update(0.002, 50.002, 50.002).ok
    assert odo.x == pytest.approx(x + RHO * 0.002, abs=1e-12)


def test_velocity_window_is_the_mean_over_the_period():
    odo = DiffDriveOdometry(RHO, D)
    win = VelocityWindow()
    odo.update(0.0, 0.0, 0.0)
    feed(odo, 0.0, 0.001, 10, 1.0, 3.0)
    win.mean(odo)
    phi = feed(odo, 0.01, 0.001, 5, 1.0, 3.0, phi0=(0.01, 0.03))
    feed(odo, 0.015, 0.001, 5, 3.0, 1.0, phi0=phi)
    v, w = win.mean(odo)
    assert v == pytest.approx(RHO * 2.0)
    assert w == pytest.approx(0.0, abs=1e-12)


def test_covariances_are_finite_and_grow():
    a = np.array(pose_covariance(0.0, 0.0)).reshape(6, 6)
    b = np.array(pose_covariance(10.0, 6.0)).reshape(6, 6)
    assert np.isfinite(a).all() and np.isfinite(b).all()
    assert (np.diag(a) > 0).all()
    assert b[0, 0] > a[0, 0] and b[1, 1] > a[1, 1] and b[5, 5] > a[5, 5]
    assert np.count_nonzero(b - np.diag(np.diag(b))) == 0
    t = np.array(twist_covariance()).reshape(6, 6)
    assert np.isfinite(t).all() and (np.diag(t) > 0).all()


def test_bad_geometry_is_refused():
    with pytest.raises(ValueError):
        DiffDriveOdometry(0.0, D)
    with pytest.raises(ValueError):
        DiffDriveOdometry(RHO, float('nan'))
