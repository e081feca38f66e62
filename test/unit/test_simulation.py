"""The pybullet simulation on tiny scenes: laser model, wheels, encoders, contacts."""
import math

import numpy as np
import pytest

from progetto_esame.common.world import parse_world
from progetto_esame.sim.simulation import SimConfig, Simulation

pytest.importorskip('pybullet')


def box_room(extra_obstacles=()):
    """A 4 x 4 m walled room, robot at its centre facing +x."""
    return parse_world({
        'bounds': [0, 0, 4, 4], 'start': {'x': 2.0, 'y': 2.0, 'yaw': 0.0},
        'walls': [{'segment': [0, 0, 4, 0]}, {'segment': [4, 0, 4, 4]},
                  {'segment': [4, 4, 0, 4]}, {'segment': [0, 4, 0, 0]}],
        'obstacles': list(extra_obstacles)}, 'room.yaml')


@pytest.fixture
def sim():
    s = Simulation(box_room([{'type': 'box', 'centre': [2.9, 2.0], 'size': [0.2, 0.2, 0.5]}]),
                   config=SimConfig(renderer='tiny', laser_noise_stddev=0.0))
    s.step(100)
    yield s
    s.close()


def test_laser_ranges_match_the_true_geometry(sim):
    cfg = sim.cfg
    r = sim.scan(noise=False)
    assert r.shape == (360,)
    ang = np.linspace(cfg.laser_angle_min, cfg.laser_angle_max, cfg.laser_samples)
    laser_x = 2.0 + 0.1          # the laser is 0.1 m ahead of base_link
    truth = sim.world.raycast(laser_x, 2.0, ang, cfg.laser_range_max, min_range=cfg.laser_range_min)
    both = np.isfinite(truth) & np.isfinite(r)
    assert both.sum() > 300
    assert np.abs(r[both] - truth[both]).max() < 0.01
    assert np.array_equal(np.isfinite(r), np.isfinite(truth))
    # straight ahead: the obstacle's face at x = 2.8, seen from the laser at 2.1
    assert r[np.argmin(np.abs(ang))] == pytest.approx(0.7, abs=0.005)


def test_laser_no_return_is_inf_and_limits_hold():
    s = Simulation(parse_world({'bounds': [-10, -10, 10, 10], 'start': {'x': 0, 'y': 0},
                                'walls': [{'segment': [0.2, -0.3, 0.2, 0.3]},
                                          {'segment': [-9, -9, -9, 9]}]}),
                   config=SimConfig(renderer='tiny', laser_noise_stddev=0.05))
    try:
        r = s.scan()
        ang = np.linspace(-3.14, 3.14, 360)
        # a wall 0.1 m in front of the laser (closer than range_min 0.15) and one 9 m
        # behind (beyond range_max 4): neither returns
        assert np.isinf(r[np.abs(ang) < 0.3]).all()
        assert np.isinf(r[np.abs(ang) > 2.9]).all()
        finite = r[np.isfinite(r)]
        assert finite.size == 0 or (finite.min() >= 0.15 and finite.max() <= 4.0)
    finally:
        s.close()


def test_laser_noise_has_the_configured_spread(sim):
    sim.cfg.laser_noise_stddev = 0.01
    clean = sim.scan(noise=False)
    errs = np.concatenate([(sim.scan() - clean)[np.isfinite(clean)] for _ in range(20)])
    assert np.std(errs) == pytest.approx(0.01, rel=0.1)


def test_equal_wheel_speeds_drive_straight(sim):
    (x0, y0, _), _ = sim.true_pose()
    w = 2.0
    sim.apply_wheel_speeds(w, w)
    sim.step(1000)                    # accelerate, then measure a steady 2 s
    (x1, y1, _), _ = sim.true_pose()
    enc1, _ = sim.wheel_states()
    sim.step(2000)
    (x2, y2, yaw2), (vx, vy, wz) = sim.true_pose()
    enc2, vel = sim.wheel_states()
    dist = math.hypot(x2 - x1, y2 - y1)
    assert dist == pytest.approx(0.033 * w * 2.0, rel=0.02)
    assert abs(yaw2) < 0.01 and abs(vy) < 1e-3
    assert vel == pytest.approx([w, w], rel=0.01)
    # encoders integrate the wheel angle (no slip configured)
    assert enc2 - enc1 == pytest.approx([w * 2.0, w * 2.0], rel=0.01)


def test_slip_noise_makes_encoders_disagree_with_the_motion():
    s = Simulation(box_room(), config=SimConfig(renderer='tiny', wheel_slip_bias_stddev=0.05,
                                                wheel_slip_stddev=0.05, seed=3))
    try:
        s.apply_wheel_speeds(1.5, 1.5)
        e0, _ = s.wheel_states()
        s.step(2000)
        e1, _ = s.wheel_states()
        true_turn = 1.5 * 2.0
        assert np.abs((e1 - e0) / true_turn - 1.0).max() > 0.005
    finally:
        s.close()


def test_slip_noise_of_a_seed_does_not_depend_on_the_laser_draws():
    """A seed means the same encoder errors, however many laser scans (and noise draws)
    were taken meanwhile: the slam rostest relies on it for a reproducible drift."""
    readings = []
    for scans_every in (0, 7):
        s = Simulation(box_room(), config=SimConfig(renderer='tiny', wheel_slip_bias_stddev=0.01,
                                                    wheel_slip_stddev=0.05, seed=5,
                                                    laser_noise_stddev=0.01))
        try:
            s.apply_wheel_speeds(1.0, 1.2)
            for k in range(300):
                s.step(5)
                if scans_every and k % scans_every == 0:
                    s.scan()
            readings.append(s.wheel_states()[0])
        finally:
            s.close()
    np.testing.assert_allclose(readings[0], readings[1], rtol=0, atol=1e-12)


def test_contacts_with_walls_are_counted(sim):
    assert sim.contact_count == 0
    sim.apply_wheel_speeds(3.0, 3.0)        # straight into the obstacle 0.6 m ahead
    sim.step(8000)
    assert sim.contact_count >= 1
    assert sim.last_contact == 'obstacle_0'


def test_set_pose_teleports(sim):
    sim.set_pose(1.0, 3.0, 1.0)
    sim.step(10)
    (x, y, yaw), _ = sim.true_pose()
    assert (x, y, yaw) == pytest.approx((1.0, 3.0, 1.0), abs=2e-3)
