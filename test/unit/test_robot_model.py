"""The URDF has the report's numbers."""
import pytest

from progetto_esame.common.robot_model import load_robot_model


def test_urdf_matches_the_report():
    m = load_robot_model()
    assert m.base_radius == pytest.approx(0.165)
    assert m.base_height == pytest.approx(0.071)
    assert m.base_mass == pytest.approx(2.0)
    assert m.wheel_radius == pytest.approx(0.033)
    assert m.wheel_width == pytest.approx(0.023)
    assert m.wheel_mass == pytest.approx(0.01)
    assert m.wheel_separation == pytest.approx(0.24)
    assert m.joint_origins['joint_left_wheel'][1] == pytest.approx(0.12)
    assert m.joint_origins['joint_right_wheel'][1] == pytest.approx(-0.12)
    assert m.caster_x == pytest.approx(0.12) and m.caster_radius == pytest.approx(0.018)
    assert m.caster_mass == pytest.approx(0.01)
    # sensors on the front
    assert m.mount('laser')[0] > 0 and m.mount('camera')[0] == pytest.approx(0.165)


def test_camera_mount_is_the_one_the_qr_geometry_assumes():
    """The QR tests and benchmark place the robot with sim.viewing's camera mount: it is
    the URDF's (x 0.165 m, height 0.077 m, the 0.25 rad upward pitch)."""
    from progetto_esame.sim.viewing import camera_mount
    m = load_robot_model()
    mount = camera_mount()
    x, y, z = m.mount('camera')
    assert (x, y, z) == pytest.approx((mount.x, 0.0, mount.z))
    assert (mount.x, mount.z, mount.pitch) == pytest.approx((0.165, 0.077, 0.25))
    roll, pitch, yaw = m.mount_rpy('camera')
    assert (roll, yaw) == (0.0, 0.0)
    assert -pitch == pytest.approx(mount.pitch)      # URDF pitch < 0 looks up
    with pytest.raises(KeyError):
        m.mount_rpy('bumper')
