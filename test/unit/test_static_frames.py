"""The URDF's fixed joints the bridge publishes at t = 0 (sim/static_frames.py)."""
import math

import numpy as np

from progetto_esame.common.robot_model import default_urdf_path, load_robot_model
from progetto_esame.sim.static_frames import fixed_joints, quaternion_from_rpy


def _matrix(q):
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def test_rpy_is_the_urdf_fixed_axis_convention():
    r, p, y = 0.3, -0.25, 1.1
    rx = np.array([[1, 0, 0], [0, math.cos(r), -math.sin(r)], [0, math.sin(r), math.cos(r)]])
    ry = np.array([[math.cos(p), 0, math.sin(p)], [0, 1, 0], [-math.sin(p), 0, math.cos(p)]])
    rz = np.array([[math.cos(y), -math.sin(y), 0], [math.sin(y), math.cos(y), 0], [0, 0, 1]])
    assert np.allclose(_matrix(quaternion_from_rpy(r, p, y)), rz @ ry @ rx, atol=1e-12)
    assert np.isclose(np.linalg.norm(quaternion_from_rpy(r, p, y)), 1.0)


def test_the_sensor_mounts_are_the_urdfs():
    joints = {j.child: j for j in fixed_joints(default_urdf_path())}
    model = load_robot_model()
    for link in ('laser', 'camera'):
        assert joints[link].parent == 'base_link'
        assert joints[link].xyz == model.mount(link)
        assert np.allclose(_matrix(joints[link].quaternion),
                           _matrix(quaternion_from_rpy(*model.mount_rpy(link))))
    assert 'camera_optical' in joints and joints['camera_optical'].parent == 'camera'
    assert 'left_wheel' not in joints and 'right_wheel' not in joints   # continuous joints
