"""The URDF's fixed joints as static transforms, for the simulator bridge to publish at
t = 0.

robot_state_publisher sends its fixed joints (base_link -> laser, camera, ...) on
/tf_static from a one-shot timer of ROS time, 1 / publish_frequency (0.05 s) after it
starts: under /use_sim_time and the lockstep that is only once the simulation has
run 50 ms, while slam_gmapping needs the laser's mount at the first scan and holds the
lockstep until it has it (the first scans then depended on a wall timeout). The
bridge publishes the same transforms, read from the same URDF, before the first step.
"""
import math
import xml.etree.ElementTree as ET
from typing import List, NamedTuple, Tuple

__all__ = ['FixedJoint', 'fixed_joints', 'quaternion_from_rpy']


class FixedJoint(NamedTuple):
    """One fixed joint: parent and child link, translation (m), rotation (x, y, z, w)."""
    parent: str
    child: str
    xyz: Tuple[float, float, float]
    quaternion: Tuple[float, float, float, float]


def quaternion_from_rpy(roll: float, pitch: float, yaw: float) -> Tuple[float, float, float, float]:
    """(x, y, z, w) of the URDF's fixed-axis roll, pitch, yaw (rad): R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr = math.cos(0.5 * roll), math.sin(0.5 * roll)
    cp, sp = math.cos(0.5 * pitch), math.sin(0.5 * pitch)
    cy, sy = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
    return (sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
            cr * cp * cy + sr * sp * sy)


def _floats(text: str) -> Tuple[float, float, float]:
    v = [float(s) for s in (text or '0 0 0').split()]
    if len(v) != 3:
        raise ValueError('want 3 numbers, got %r' % text)
    return (v[0], v[1], v[2])


def fixed_joints(urdf_path: str) -> List[FixedJoint]:
    """Every ``type="fixed"`` joint of the URDF file, in file order."""
    root = ET.parse(urdf_path).getroot()
    out = []
    for j in root.iter('joint'):
        if j.get('type') != 'fixed':
            continue
        origin = j.find('origin')
        xyz = _floats(origin.get('xyz')) if origin is not None else (0.0, 0.0, 0.0)
        rpy = _floats(origin.get('rpy')) if origin is not None else (0.0, 0.0, 0.0)
        out.append(FixedJoint(j.find('parent').get('link'), j.find('child').get('link'), xyz,
                              quaternion_from_rpy(*rpy)))
    return out
