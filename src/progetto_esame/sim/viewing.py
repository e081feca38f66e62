"""Where a marker is seen from: the viewing geometry the QR tests and benchmark use to
place the robot, and the ground truth of what its camera should decode.

The camera's mount (x ahead of base_link, height, upward pitch) is read from the URDF
(:mod:`progetto_esame.common.robot_model`), its horizontal field of view is the
simulator's (:class:`progetto_esame.sim.simulation.SimConfig`).
"""
import functools
import math
from typing import NamedTuple, Optional, Tuple

import numpy as np

from progetto_esame.common.geometry import wrap_angle
from progetto_esame.common.robot_model import load_robot_model

__all__ = ['CameraMount', 'camera_mount', 'viewing_pose', 'robot_fits', 'markers_in_view']


class CameraMount(NamedTuple):
    """The camera in base_link: ``x`` m ahead, ``z`` m above the ground, optical axis
    ``pitch`` rad above the horizontal, horizontal field of view ``hfov`` rad."""
    x: float
    z: float
    pitch: float
    hfov: float


@functools.lru_cache(maxsize=1)
def camera_mount() -> CameraMount:
    """The camera's mount from urdf/my_robot.urdf (URDF pitch < 0 looks up) and the
    simulator's field of view."""
    from progetto_esame.sim.simulation import SimConfig
    m = load_robot_model()
    x, _, z = m.mount('camera')
    pitch = m.mount_rpy('camera')[1]
    return CameraMount(float(x), float(z), float(-pitch), float(SimConfig().camera_hfov))


def viewing_pose(marker, distance: float, angle: float, bearing: float = 0.0,
                 camera_x: Optional[float] = None) -> Tuple[float, float, float]:
    """The base_link pose (x, y, yaw) whose camera sees ``marker`` from ``distance`` m
    (horizontal, camera to the marker's centre) at viewing ``angle`` rad off the
    marker's normal (positive counter-clockwise seen from above), with the marker
    ``bearing`` rad left of the optical axis."""
    camera_x = camera_mount().x if camera_x is None else camera_x
    a = marker.facing + angle
    cx, cy = marker.x + distance * math.cos(a), marker.y + distance * math.sin(a)
    yaw = a + math.pi - bearing
    return cx - camera_x * math.cos(yaw), cy - camera_x * math.sin(yaw), yaw


def robot_fits(world, x: float, y: float, radius: float = 0.2) -> bool:
    """True when a disc of ``radius`` m at (x, y) is inside the world and touches no solid
    (the robot's base is 0.165 m in radius)."""
    if not world.inside(x, y):
        return False
    rays = world.raycast(x, y, np.linspace(-math.pi, math.pi, 48, endpoint=False), radius)
    return not np.isfinite(rays).any()


def markers_in_view(world, pose, hfov: Optional[float] = None, max_distance: float = 8.0,
                    camera_x: Optional[float] = None):
    """The markers whose centre the camera of base_link ``pose`` (x, y, yaw) sees: a list
    of (marker, distance m, viewing angle rad, bearing rad) for the markers within the
    horizontal field of view, in front of their printed side, with a clear line of
    sight (to the centre and both edges) and closer than ``max_distance``."""
    mount = camera_mount()
    hfov = mount.hfov if hfov is None else hfov
    camera_x = mount.x if camera_x is None else camera_x
    x, y, yaw = pose
    cx, cy = x + camera_x * math.cos(yaw), y + camera_x * math.sin(yaw)
    out = []
    for m in world.markers:
        dx, dy = cx - m.x, cy - m.y
        d = math.hypot(dx, dy)
        angle = wrap_angle(math.atan2(dy, dx) - m.facing)
        bearing = wrap_angle(math.atan2(-dy, -dx) - yaw)
        if d > max_distance or abs(angle) >= math.pi / 2 or abs(bearing) > hfov / 2:
            continue
        ex, ey = -math.sin(m.facing) * m.size / 2, math.cos(m.facing) * m.size / 2
        clear = True
        for px, py in ((m.x, m.y), (m.x + ex, m.y + ey), (m.x - ex, m.y - ey)):
            r = math.hypot(px - cx, py - cy)
            hit = world.raycast(cx, cy, [math.atan2(py - cy, px - cx)], r + 0.5)[0]
            clear = clear and hit >= r - 0.03
        if clear:
            out.append((m, d, angle, bearing))
    return out
