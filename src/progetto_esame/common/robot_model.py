"""The robot's geometry read from its URDF: one source for the simulator, odometry and control.

Odometry and control need the wheel radius rho and the wheel separation D; the
report gives rho = 0.033 m and D = 0.24 m, and :func:`load_robot_model` reads them
from urdf/my_robot.urdf so the numbers can never disagree with the model.
"""
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from typing import Dict, Optional, Tuple

from .paths import package_path

__all__ = ['RobotModel', 'load_robot_model', 'default_urdf_path']


def default_urdf_path() -> str:
    """Path of the robot's URDF in this package's source tree."""
    return package_path('urdf', 'my_robot.urdf')


@dataclass
class RobotModel:
    """Dimensions (m) and masses (kg) of the differential-drive robot."""
    base_radius: float
    base_height: float
    base_mass: float
    wheel_radius: float          # rho
    wheel_width: float
    wheel_mass: float
    wheel_separation: float      # D, distance between the two wheels' centres
    caster_radius: float
    caster_mass: float
    caster_x: float
    joint_origins: Dict[str, Tuple[float, float, float]]   # joint name -> xyz in parent
    joint_rpy: Dict[str, Tuple[float, float, float]]       # joint name -> roll pitch yaw (rad)
    link_parent: Dict[str, Tuple[str, str]] = field(default_factory=dict)  # child -> (joint, parent)

    def mount(self, link: str) -> Tuple[float, float, float]:
        """xyz of a sensor link ('laser', 'camera') in base_link."""
        for j, xyz in self.joint_origins.items():
            if j == 'joint_' + link:
                return xyz
        raise KeyError('no joint_%s in the URDF' % link)

    def mount_rpy(self, link: str) -> Tuple[float, float, float]:
        """Roll, pitch, yaw (rad) of a sensor link in base_link (pitch < 0 looks up)."""
        if 'joint_' + link not in self.joint_rpy:
            raise KeyError('no joint_%s in the URDF' % link)
        return self.joint_rpy['joint_' + link]


    def height(self, link: str) -> float:
        """Height (m) of ``link``'s origin above base_link (base_link is on the floor):
        the joints' z offsets summed up the chain (the URDF's joints above the sensors
        are not rotated about x or y)."""
        z, name = 0.0, link
        while name in self.link_parent:
            joint, name = self.link_parent[name]
            z += self.joint_origins[joint][2]
        if name != 'base_link':
            raise KeyError('link %s does not hang from base_link in the URDF' % link)
        return z


def _xyz(elem, attr: str = 'xyz') -> Tuple[float, float, float]:
    o = elem.find('origin')
    if o is None:
        return (0.0, 0.0, 0.0)
    return tuple(float(v) for v in o.get(attr, '0 0 0').split())


def load_robot_model(path: Optional[str] = None) -> RobotModel:
    """Reads the robot's dimensions from a URDF (default: this package's my_robot.urdf)."""
    root = ET.parse(path or default_urdf_path()).getroot()
    links = {lk.get('name'): lk for lk in root.findall('link')}
    joints = {j.get('name'): j for j in root.findall('joint')}

    def cyl(link: str) -> Tuple[float, float]:
        # the visual is the true shape (the wheels collide as spheres)
        c = links[link].find('visual/geometry/cylinder')
        return float(c.get('radius')), float(c.get('length'))

    def mass(link: str) -> float:
        return float(links[link].find('inertial/mass').get('value'))

    base_r, base_h = cyl('chassis')
    wheel_r, wheel_w = cyl('left_wheel')
    left_y = _xyz(joints['joint_left_wheel'])[1]
    right_y = _xyz(joints['joint_right_wheel'])[1]
    caster = links['caster_wheel'].find('collision/geometry/sphere')
    return RobotModel(
        base_radius=base_r, base_height=base_h, base_mass=mass('chassis'),
        wheel_radius=wheel_r, wheel_width=wheel_w, wheel_mass=mass('left_wheel'),
        wheel_separation=abs(left_y - right_y),
        caster_radius=float(caster.get('radius')), caster_mass=mass('caster_wheel'),
        caster_x=_xyz(joints['joint_caster_wheel'])[0],
        joint_origins={n: _xyz(j) for n, j in joints.items()},
        joint_rpy={n: _xyz(j, 'rpy') for n, j in joints.items()},
        link_parent={j.find('child').get('link'): (n, j.find('parent').get('link'))
                     for n, j in joints.items()})
