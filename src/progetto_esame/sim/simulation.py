"""The pybullet simulation of the robot and its world (what Gazebo did in the report).

:class:`Simulation` builds a :class:`~progetto_esame.common.world.World` in pybullet, loads
the robot's URDF, drives its wheels as velocity motors with a torque limit, and
gives the sensors: wheel encoders (with optional slip noise), a 2D laser, an RGB
camera and the true pose. It has no ROS in it: the ``sim_bridge`` node wraps it
and unit tests drive it directly.
"""
import contextlib
import math
import os
import pkgutil
import sys
import tempfile
from dataclasses import dataclass
from typing import Optional, Tuple

import cv2
import numpy as np

from ..common.robot_model import default_urdf_path
from ..common.world import Box, World
from .markers import qr_texture

__all__ = ['SimConfig', 'Simulation', 'default_urdf_path', 'laser_angles']


def laser_angles(angle_min: float, angle_max: float, n: int) -> np.ndarray:
    """Beam angles of a scan of ``n`` rays from ``angle_min`` to ``angle_max`` inclusive."""
    return np.linspace(angle_min, angle_max, n)


@dataclass
class SimConfig:
    """Simulation parameters; defaults are the report's (Gazebo's) values."""
    dt: float = 0.001                  # physics step (s), Gazebo's 1 ms
    # laser: 360 rays over [-3.14, 3.14], 0.15-4.0 m, Gaussian noise (m)
    laser_samples: int = 360
    laser_angle_min: float = -3.14
    laser_angle_max: float = 3.14
    laser_range_min: float = 0.15
    laser_range_max: float = 4.0
    laser_noise_stddev: float = 0.01
    # camera: 1280x720 RGB, horizontal field of view (rad), clipping planes (m)
    camera_width: int = 1280
    camera_height: int = 720
    camera_hfov: float = 1.39
    camera_near: float = 0.02
    camera_far: float = 30.0
    renderer: str = 'auto'             # 'egl', 'tiny', 'auto' (EGL when it loads) or 'none'
    # wheels: velocity motors with a torque limit (N m); friction coefficients
    wheel_max_torque: float = 0.5
    wheel_friction: float = 1.0
    floor_friction: float = 1.0
    # encoder slip noise: per-wheel relative error of each angle increment, a
    # constant bias drawn once (stddev) plus white noise redrawn every slip_period
    wheel_slip_bias_stddev: float = 0.0
    wheel_slip_stddev: float = 0.0
    wheel_slip_period: float = 0.1
    seed: int = 0
    contact_debounce: float = 0.05     # s without touching before a new contact counts


@contextlib.contextmanager
def _quiet_stdout(enabled=True):
    """Silences what pybullet's C code prints on stdout while it sets up (EGL banners,
    the expected 'no inertial data for base_link'); Python's own output is kept."""
    if not enabled:
        yield
        return
    sys.stdout.flush()
    saved = os.dup(1)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        os.close(devnull)


def _quat_to_matrix(q) -> np.ndarray:
    x, y, z, w = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def _write_quad_obj(path, size):
    """A square of side ``size`` in the y-z plane facing +x, as a Wavefront OBJ with uvs.

    Seen from the front, the image's columns run to the viewer's right (+y) and its
    rows downwards (-z). A file rather than vertices in memory: pybullet's EGL
    renderer only takes meshes from files."""
    s = size / 2.0
    with open(path, 'w') as f:
        f.write('# QR marker quad\n'
                'v 0 %(s)f %(s)f\nv 0 %(m)f %(s)f\nv 0 %(m)f %(m)f\nv 0 %(s)f %(m)f\n'
                'vt 1 1\nvt 0 1\nvt 0 0\nvt 1 0\n'
                'vn 1 0 0\n'
                'f 1/1/1 2/2/1 3/3/1\nf 1/1/1 3/3/1 4/4/1\n' % {'s': s, 'm': -s})


class Simulation:
    """A pybullet world with the robot in it, stepped at a fixed ``dt``.

    One instance owns one pybullet physics client, so several can live in one
    process (tests). ``robot=False`` builds the static world alone (for rendering
    it in another process: :class:`~progetto_esame.sim.camera_worker.CameraWorker`)."""

    LEFT, RIGHT = 0, 1

    def __init__(self, world: World, urdf_path: Optional[str] = None,
                 config: Optional[SimConfig] = None, gui: bool = False,
                 start_pose: Optional[Tuple[float, float, float]] = None,
                 robot: bool = True):
        import pybullet as p
        self.p = p
        self.world = world
        self.cfg = config or SimConfig()
        self._rng = np.random.default_rng(self.cfg.seed)           # laser noise
        # the slip noise has its own stream: its draws come at fixed sim times, so a
        # seed gives the same encoder errors in every run, however many laser draws
        # (hits per scan) came between them
        self._slip_rng = np.random.default_rng([self.cfg.seed, 1])
        with _quiet_stdout(not gui):
            self.cid = p.connect(p.GUI if gui else p.DIRECT)
            if self.cid < 0:
                raise RuntimeError('pybullet: cannot connect (gui=%s)' % gui)
            self.renderer_name = self._setup_renderer(gui)
            p.setGravity(0, 0, -9.81, physicsClientId=self.cid)
            p.setTimeStep(self.cfg.dt, physicsClientId=self.cid)
            self._tmpdir = tempfile.TemporaryDirectory(prefix='progetto_esame_sim_')
            self.body_names = {}
            self._build_world()
            if not robot:                # the static world alone, for a CameraWorker
                if self.renderer_name == 'egl':
                    self.render([0, 0, 1], [1, 0, 0], [0, 0, 1])   # prints its GL banner
                return
            self._load_robot(urdf_path or default_urdf_path(), start_pose or world.start)
            if self.renderer_name == 'egl':
                self.camera_image()      # the first EGL frame prints its GL banner
        self.time = 0.0
        self.steps = 0
        self._cmd = [0.0, 0.0]
        self._enc = np.zeros(2)          # encoder angles (rad), slip included
        self._true_angle = self._read_wheel_angles()
        self._slip_bias = self._slip_rng.normal(0.0, self.cfg.wheel_slip_bias_stddev, 2) \
            if self.cfg.wheel_slip_bias_stddev > 0 else np.zeros(2)
        self._slip_now = np.zeros(2)
        self._slip_next_t = 0.0
        self.contact_count = 0
        self.last_contact = None
        self._touching = {}              # body id -> sim time of the last contact
        ang = laser_angles(self.cfg.laser_angle_min, self.cfg.laser_angle_max,
                           self.cfg.laser_samples)
        self._ray_dirs = np.stack([np.cos(ang), np.sin(ang), np.zeros_like(ang)], 1)

    # ------------------------------------------------------------------ setup
    def _setup_renderer(self, gui):
        p = self.p
        want = self.cfg.renderer
        if want not in ('auto', 'egl', 'tiny', 'none'):
            raise ValueError("renderer must be 'auto', 'egl', 'tiny' or 'none', got %r" % want)
        if want == 'none' and not gui:
            self._render_flag = None     # physics only (a CameraWorker renders elsewhere)
            return 'none'
        self._render_flag = p.ER_TINY_RENDERER
        if gui:
            self._render_flag = p.ER_BULLET_HARDWARE_OPENGL
            return 'gui-opengl'
        if want in ('auto', 'egl'):
            egl = pkgutil.get_loader('eglRenderer')
            plugin = -1
            if egl is not None:
                plugin = p.loadPlugin(egl.get_filename(), '_eglRendererPlugin',
                                      physicsClientId=self.cid)
            if plugin >= 0:
                self._render_flag = p.ER_BULLET_HARDWARE_OPENGL
                return 'egl'
            if want == 'egl':
                raise RuntimeError('pybullet: the eglRenderer plugin did not load')
        return 'tiny'

    def _visual_box(self, half, rgba):
        return self.p.createVisualShape(self.p.GEOM_BOX, halfExtents=half, rgbaColor=rgba,
                                        physicsClientId=self.cid)

    def _build_world(self):
        p, cid = self.p, self.cid
        xmin, ymin, xmax, ymax = self.world.bounds
        half = [(xmax - xmin) / 2 + 1.0, (ymax - ymin) / 2 + 1.0, 0.01]
        # every body gets a visual shape: the EGL renderer crashes on bodies without one
        self.floor = p.createMultiBody(
            0, p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=cid),
            self._visual_box(half, [0.78, 0.78, 0.76, 1]),
            basePosition=[(xmin + xmax) / 2, (ymin + ymax) / 2, -0.01], physicsClientId=cid)
        p.changeDynamics(self.floor, -1, lateralFriction=self.cfg.floor_friction,
                         physicsClientId=cid)
        self.body_names[self.floor] = 'floor'
        self.solid_ids = set()
        for s in self.world.solids:
            if isinstance(s, Box):
                h = [s.sx / 2, s.sy / 2, s.sz / 2]
                col = p.createCollisionShape(p.GEOM_BOX, halfExtents=h, physicsClientId=cid)
                rgba = [0.93, 0.91, 0.86, 1] if s.kind == 'wall' else [0.72, 0.55, 0.35, 1]
                vis = self._visual_box(h, rgba)
                orn = p.getQuaternionFromEuler([0, 0, s.yaw])
                pos = [s.cx, s.cy, s.z + s.sz / 2]
            else:
                col = p.createCollisionShape(p.GEOM_CYLINDER, radius=s.radius, height=s.height,
                                             physicsClientId=cid)
                vis = p.createVisualShape(p.GEOM_CYLINDER, radius=s.radius, length=s.height,
                                          rgbaColor=[0.4, 0.45, 0.6, 1], physicsClientId=cid)
                orn = [0, 0, 0, 1]
                pos = [s.cx, s.cy, s.z + s.height / 2]
            b = p.createMultiBody(0, col, vis, basePosition=pos, baseOrientation=orn,
                                  physicsClientId=cid)
            self.body_names[b] = s.name
            self.solid_ids.add(b)
        self.marker_ids = {}
        for m in self.world.markers:
            self.marker_ids[m.id] = self._add_marker(m)

    def _marker_pose(self, x, y, height, facing):
        """pybullet position and orientation of a marker quad on a wall at (x, y)."""
        # 1 cm off the wall, so the renderer does not mix the two surfaces: with the
        # EGL depth buffer and the 0.02 m near plane, 2 mm z-fought into stripes from
        # 2 m off-axis and hid the marker behind the wall from 4 m head-on
        ox, oy = 0.01 * math.cos(facing), 0.01 * math.sin(facing)
        return ([x + ox, y + oy, height],
                self.p.getQuaternionFromEuler([0, 0, facing]))

    def place_marker(self, marker_id: str, x: float, y: float, height: float, facing: float) -> None:
        """Moves marker ``marker_id``'s quad to the wall point (x, y) (m), its centre
        ``height`` m up, printed side towards ``facing`` (rad): what-if layouts for the
        detector's tests and benchmark (the markers are visual only, the laser does not
        see them)."""
        if marker_id not in self.marker_ids:
            raise KeyError('no marker %r (markers: %s)' % (marker_id, ', '.join(self.marker_ids)))
        pos, orn = self._marker_pose(x, y, height, facing)
        self.p.resetBasePositionAndOrientation(self.marker_ids[marker_id], pos, orn,
                                               physicsClientId=self.cid)

    def _add_marker(self, m):
        """A QR code as a textured quad (a mesh with uvs, so the image is not tiled)."""
        p, cid = self.p, self.cid
        safe = ''.join(c if c.isalnum() else '_' for c in m.id)
        png = os.path.join(self._tmpdir.name, 'qr_%s.png' % safe)
        cv2.imwrite(png, qr_texture(m.id))
        tex = p.loadTexture(png, physicsClientId=cid)
        # one mesh file per marker: pybullet's EGL renderer caches a mesh by file name
        # with the first texture given to it, so a shared quad showed id1 everywhere
        obj = os.path.join(self._tmpdir.name, 'quad_%s.obj' % safe)
        _write_quad_obj(obj, m.size)
        vis = p.createVisualShape(p.GEOM_MESH, fileName=obj, rgbaColor=[1, 1, 1, 1],
                                  physicsClientId=cid)
        pos, orn = self._marker_pose(m.x, m.y, m.height, m.facing)
        b = p.createMultiBody(0, -1, vis, basePosition=pos, baseOrientation=orn,
                              physicsClientId=cid)
        p.changeVisualShape(b, -1, textureUniqueId=tex, physicsClientId=cid)
        self.body_names[b] = 'marker_' + m.id
        return b

    def _load_robot(self, urdf_path, pose):
        p, cid = self.p, self.cid
        if not os.path.isfile(urdf_path):
            raise FileNotFoundError('robot URDF not found: %s' % urdf_path)
        self.robot = p.loadURDF(urdf_path, basePosition=[0, 0, 0],
                                flags=p.URDF_USE_INERTIA_FROM_FILE | p.URDF_USE_IMPLICIT_CYLINDER,
                                physicsClientId=cid)
        self.body_names[self.robot] = 'robot'
        self.joint = {}
        self.link = {}
        for j in range(p.getNumJoints(self.robot, physicsClientId=cid)):
            info = p.getJointInfo(self.robot, j, physicsClientId=cid)
            self.joint[info[1].decode()] = j
            self.link[info[12].decode()] = j
        self.wheel_joints = [self.joint['joint_left_wheel'], self.joint['joint_right_wheel']]
        # the URDF's root base_link has no inertial (for KDL); pybullet would give it
        # 1 kg, so it gets a negligible mass: the chassis link carries the body
        p.changeDynamics(self.robot, -1, mass=1e-4, localInertiaDiagonal=[1e-8] * 3,
                         physicsClientId=cid)
        # inertial frame of the base relative to the base_link frame (pybullet's
        # base pose is the base's centre of mass)
        dyn = p.getDynamicsInfo(self.robot, -1, physicsClientId=cid)
        self._com_offset = np.array(dyn[3])
        for j in range(p.getNumJoints(self.robot, physicsClientId=cid)):
            p.setJointMotorControl2(self.robot, j, p.VELOCITY_CONTROL, targetVelocity=0,
                                    force=0, physicsClientId=cid)
        for jw in self.wheel_joints:
            p.changeDynamics(self.robot, jw, lateralFriction=self.cfg.wheel_friction,
                             rollingFriction=0.0, spinningFriction=0.0, physicsClientId=cid)
        caster = self.link['caster_wheel']
        p.changeDynamics(self.robot, caster, lateralFriction=0.0, rollingFriction=0.0,
                         spinningFriction=0.0, physicsClientId=cid)
        p.changeDynamics(self.robot, self.link['chassis'], lateralFriction=0.3,
                         physicsClientId=cid)
        self.set_pose(*pose)
        self.apply_wheel_speeds(0.0, 0.0)

    # --------------------------------------------------------------- actuation
    def apply_wheel_speeds(self, left: float, right: float) -> None:
        """Sets the wheels' velocity motor targets (rad/s); the torque limit applies."""
        self._cmd = [float(left), float(right)]
        for j, w in zip(self.wheel_joints, self._cmd):
            self.p.setJointMotorControl2(self.robot, j, self.p.VELOCITY_CONTROL,
                                         targetVelocity=w, force=self.cfg.wheel_max_torque,
                                         physicsClientId=self.cid)

    def set_pose(self, x: float, y: float, yaw: float) -> None:
        """Teleports the robot (base_link on the ground at x, y, heading yaw) at rest."""
        p = self.p
        rot = _quat_to_matrix(p.getQuaternionFromEuler([0, 0, yaw]))
        com = np.array([x, y, 0.001]) + rot @ self._com_offset
        p.resetBasePositionAndOrientation(self.robot, com.tolist(),
                                          p.getQuaternionFromEuler([0, 0, yaw]),
                                          physicsClientId=self.cid)
        p.resetBaseVelocity(self.robot, [0, 0, 0], [0, 0, 0], physicsClientId=self.cid)
        for j in self.wheel_joints:
            st = p.getJointState(self.robot, j, physicsClientId=self.cid)
            p.resetJointState(self.robot, j, st[0], 0.0, physicsClientId=self.cid)

    # ---------------------------------------------------------------- stepping
    def step(self, n: int = 1) -> None:
        """Advances the physics by ``n`` steps of ``dt``; updates encoders and contacts."""
        p, cid = self.p, self.cid
        for _ in range(n):
            p.stepSimulation(physicsClientId=cid)
            self.steps += 1
            self.time = self.steps * self.cfg.dt
            self._update_encoders()
            self._update_contacts()

    def _read_wheel_angles(self) -> np.ndarray:
        st = self.p.getJointStates(self.robot, self.wheel_joints, physicsClientId=self.cid)
        return np.array([st[0][0], st[1][0]])

    def _update_encoders(self):
        ang = self._read_wheel_angles()
        delta = ang - self._true_angle
        self._true_angle = ang
        cfg = self.cfg
        if cfg.wheel_slip_stddev > 0 and self.time >= self._slip_next_t:
            self._slip_now = self._slip_rng.normal(0.0, cfg.wheel_slip_stddev, 2)
            self._slip_next_t = self.time + cfg.wheel_slip_period
        self._enc += delta * (1.0 + self._slip_bias + self._slip_now)

    def _update_contacts(self):
        p, cid = self.p, self.cid
        now = self.time
        for c in p.getContactPoints(bodyA=self.robot, physicsClientId=cid):
            other = c[2]
            if other not in self.solid_ids:
                continue
            last = self._touching.get(other)
            if last is None or now - last > self.cfg.contact_debounce:
                self.contact_count += 1
                self.last_contact = self.body_names.get(other, str(other))
            self._touching[other] = now

    # ------------------------------------------------------------------ sensing
    def wheel_states(self):
        """Encoder angles (rad, slip noise included) and true wheel speeds (rad/s)."""
        st = self.p.getJointStates(self.robot, self.wheel_joints, physicsClientId=self.cid)
        return self._enc.copy(), np.array([st[0][1], st[1][1]])

    def true_pose(self):
        """Ground truth of base_link: (x, y, yaw) and body-frame (v_x, v_y, omega_z)."""
        p = self.p
        pos, orn = p.getBasePositionAndOrientation(self.robot, physicsClientId=self.cid)
        lin, ang = p.getBaseVelocity(self.robot, physicsClientId=self.cid)
        rot = _quat_to_matrix(orn)
        r = rot @ self._com_offset
        origin = np.array(pos) - r
        v_origin = np.array(lin) - np.cross(np.array(ang), r)
        v_body = rot.T @ v_origin
        yaw = math.atan2(rot[1, 0], rot[0, 0])
        w_body = rot.T @ np.array(ang)
        return (origin[0], origin[1], yaw), (v_body[0], v_body[1], w_body[2])

    def link_pose(self, name: str):
        """World position and rotation matrix of a robot link (e.g. 'laser', 'camera')."""
        st = self.p.getLinkState(self.robot, self.link[name], computeForwardKinematics=True,
                                 physicsClientId=self.cid)
        return np.array(st[4]), _quat_to_matrix(st[5])

    def scan(self, noise: bool = True) -> np.ndarray:
        """One laser sweep: ranges (m) from the laser frame; ``inf`` where nothing is hit.

        Each ray is cast from range_min to range_max, so a hit at fraction f lies at
        range_min + f (range_max - range_min)."""
        cfg = self.cfg
        pos, rot = self.link_pose('laser')
        dirs = self._ray_dirs @ rot.T
        start = pos + dirs * cfg.laser_range_min
        end = pos + dirs * cfg.laser_range_max
        hits = self.p.rayTestBatch(start.tolist(), end.tolist(), physicsClientId=self.cid)
        frac = np.array([h[2] if h[0] >= 0 and h[0] != self.robot else np.inf for h in hits])
        ranges = cfg.laser_range_min + frac * (cfg.laser_range_max - cfg.laser_range_min)
        if noise and cfg.laser_noise_stddev > 0:
            hit = np.isfinite(ranges)
            ranges[hit] += self._rng.normal(0.0, cfg.laser_noise_stddev, int(hit.sum()))
            ranges[hit] = np.clip(ranges[hit], cfg.laser_range_min, cfg.laser_range_max)
        return ranges

    def camera_intrinsics(self):
        """Pinhole intrinsics (fx, fy, cx, cy) in pixels of the simulated camera."""
        w, h = self.cfg.camera_width, self.cfg.camera_height
        fx = (w / 2.0) / math.tan(self.cfg.camera_hfov / 2.0)
        return fx, fx, w / 2.0, h / 2.0

    def camera_view(self):
        """The camera link's eye position, forward (its x axis) and up (z) vectors."""
        pos, rot = self.link_pose('camera')
        return pos, rot[:, 0], rot[:, 2]

    def render(self, eye, forward, up) -> np.ndarray:
        """An RGB frame (H x W x 3 uint8) of the camera model from ``eye`` along ``forward``."""
        p, cfg = self.p, self.cfg
        if self._render_flag is None:
            raise RuntimeError("this Simulation was made with renderer 'none'")
        eye = np.asarray(eye, dtype=float)
        view = p.computeViewMatrix(eye.tolist(), (eye + np.asarray(forward)).tolist(),
                                   list(map(float, up)), physicsClientId=self.cid)
        aspect = cfg.camera_width / float(cfg.camera_height)
        vfov = 2.0 * math.atan(math.tan(cfg.camera_hfov / 2.0) / aspect)
        proj = p.computeProjectionMatrixFOV(math.degrees(vfov), aspect, cfg.camera_near,
                                            cfg.camera_far, physicsClientId=self.cid)
        img = p.getCameraImage(cfg.camera_width, cfg.camera_height, view, proj,
                               shadow=0, lightDirection=[0.3, 0.2, 1.0],
                               renderer=self._render_flag,
                               flags=p.ER_NO_SEGMENTATION_MASK, physicsClientId=self.cid)
        rgba = np.asarray(img[2], dtype=np.uint8).reshape(cfg.camera_height, cfg.camera_width, 4)
        return cv2.cvtColor(rgba, cv2.COLOR_RGBA2RGB)   # 10x faster than numpy's strided copy

    def camera_image(self) -> np.ndarray:
        """An RGB frame (H x W x 3 uint8) from the camera link, looking along its x axis."""
        return self.render(*self.camera_view())

    def close(self) -> None:
        """Disconnects pybullet and removes the marker textures."""
        try:
            self.p.disconnect(physicsClientId=self.cid)
        except Exception:
            pass
        self._tmpdir.cleanup()
