"""A kinematic stand-in for simulator + control, for the planner's unit tests (no ROS).

The robot is a unicycle driven the way docs/interfaces.md says the control node
uses planner_msg: the force is integrated into a desired velocity saturated at
v_max, the robot turns towards it at up to omega_max and moves at the desired
speed times cos(heading error); theta_acc spins it in place; stay_still stops it.
Scans are exact, from World.raycast at the laser's mount (0.1 m ahead, 0.15 m up).
"""
import math

import numpy as np

from progetto_esame.common.robot_model import load_robot_model
from progetto_esame.planning.potential_field import Scan

V_MAX = 0.066
OMEGA_MAX = 0.275
ROBOT_RADIUS = load_robot_model().base_radius   # m (the URDF's chassis)
LASER_X = 0.1
LASER_Z = 0.1505
N_RAYS = 360
ANGLE_MIN = -3.14
ANGLE_INC = 6.28 / (N_RAYS - 1)


def cached(world):
    """``world`` with its segments computed once per height (raycast calls segments()
    on every sweep, which dominates these tests' time); returns the same object."""
    if getattr(world, '_segments_cached', False):
        return world
    cache, compute = {}, world.segments

    def segments(height=None):
        if height not in cache:
            cache[height] = compute(height)
        return cache[height]
    world.segments = segments
    world._segments_cached = True
    return world


def make_scan(world, pose, noise=0.0, rng=None):
    """The laser sweep the robot at ``pose`` sees in ``world`` (inf = no return)."""
    cached(world)
    x, y, yaw = pose
    lx, ly = x + LASER_X * math.cos(yaw), y + LASER_X * math.sin(yaw)
    ang = ANGLE_MIN + ANGLE_INC * np.arange(N_RAYS)
    r = world.raycast(lx, ly, ang + yaw, 4.0, height=LASER_Z, min_range=0.15)
    if noise:
        hit = np.isfinite(r)
        r[hit] += rng.normal(0.0, noise, int(hit.sum()))
    return Scan(r, ANGLE_MIN, ANGLE_INC, 4.0, LASER_X, 0.0)


def clearance_to_solids(world, x, y):
    """Distance (m) from (x, y) to the nearest wall or obstacle edge at laser height."""
    s = world.segments(LASER_Z)
    p, e = s[:, :2], s[:, 2:] - s[:, :2]
    t = np.clip(((x - p[:, 0]) * e[:, 0] + (y - p[:, 1]) * e[:, 1]) / (e ** 2).sum(1), 0, 1)
    return float(np.hypot(p[:, 0] + t * e[:, 0] - x, p[:, 1] + t * e[:, 1] - y).min())


class KinematicRobot:
    """Unicycle + a simplified control node; counts contacts with the world."""

    def __init__(self, world, pose, dt=0.025, noise=0.0, seed=0):
        self.world = cached(world)
        self.pose = [float(pose[0]), float(pose[1]), float(pose[2])]
        self.dt = dt
        self.t = 0.0
        self.v_d = np.zeros(2)
        self.omega_d = 0.0
        self._turn = 0.0
        self.noise = noise
        self.rng = np.random.default_rng(seed)
        self.contacts = 0
        self.min_clearance = math.inf
        self.path = [tuple(self.pose)]

    def scan(self):
        return make_scan(self.world, self.pose, self.noise, self.rng)

    def apply(self, cmd):
        """Moves the robot for one step ``dt`` under planner command ``cmd``."""
        x, y, yaw = self.pose
        dt = self.dt
        if cmd.stay_still:
            self.v_d[:] = 0.0
            self.omega_d = 0.0
            v = w = 0.0
        elif cmd.theta_acc != 0.0:
            self.v_d[:] = 0.0
            self.omega_d = float(np.clip(self.omega_d + cmd.theta_acc * dt, -OMEGA_MAX, OMEGA_MAX))
            v, w = 0.0, self.omega_d
        else:
            self.omega_d = 0.0
            self.v_d += np.array([cmd.acc_x, cmd.acc_y]) * dt
            n = np.hypot(*self.v_d)
            if n > V_MAX:
                self.v_d *= V_MAX / n
                n = V_MAX
            if n < 1e-6:
                v = w = 0.0
            else:
                err = math.atan2(self.v_d[1], self.v_d[0]) - yaw
                err = (err + math.pi) % (2 * math.pi) - math.pi
                if abs(err) > 2.5 and self._turn:
                    err = abs(err) * self._turn     # keep turning the way it started
                self._turn = 1.0 if err > 0 else -1.0
                w = float(np.clip(3.0 * err, -OMEGA_MAX, OMEGA_MAX))
                v = n * max(0.0, math.cos(err))
        yaw_new = yaw + w * dt
        x += v * math.cos(yaw + w * dt / 2) * dt
        y += v * math.sin(yaw + w * dt / 2) * dt
        self.pose = [x, y, (yaw_new + math.pi) % (2 * math.pi) - math.pi]
        self.t += dt
        c = clearance_to_solids(self.world, x, y)
        self.min_clearance = min(self.min_clearance, c)
        if c < ROBOT_RADIUS:
            self.contacts += 1
        self.path.append(tuple(self.pose))


def drive(world, planner_step, pose, t_max, dt=0.025, until=None, noise=0.0, seed=0):
    """Runs ``planner_step(t, pose, scan) -> Command`` on a KinematicRobot for up to
    ``t_max`` s of sim time, or until ``until()`` is true; returns the robot."""
    robot = KinematicRobot(world, pose, dt, noise, seed)
    while robot.t < t_max:
        cmd = planner_step(robot.t, tuple(robot.pose), robot.scan())
        if until is not None and until():
            break
        robot.apply(cmd)
    return robot


def visible_markers(world, pose, max_distance=2.5, half_fov=0.6, max_obliquity=1.0):
    """Ids of the markers a camera at the robot's front would decode from ``pose``:
    within ``max_distance``, inside the field of view, seen at most ``max_obliquity``
    rad off the marker's normal, with nothing in between."""
    x, y, yaw = pose
    seen = []
    for m in world.markers:
        dx, dy = m.x - x, m.y - y
        d = math.hypot(dx, dy)
        if d > max_distance or d < 1e-6:
            continue
        bearing = math.atan2(dy, dx)
        if abs((bearing - yaw + math.pi) % (2 * math.pi) - math.pi) > half_fov:
            continue
        if abs((bearing + math.pi - m.facing + math.pi) % (2 * math.pi) - math.pi) > max_obliquity:
            continue
        hit = world.raycast(x, y, [bearing], d + 1.0, height=m.height)[0]
        if hit >= d - 0.08:
            seen.append(m.id)
    return seen


class RayMap:
    """A stand-in for the SLAM map: an occupancy grid built only from the laser's rays
    at the true pose (what the laser saw, nothing of the world file), as
    nav_msgs/OccupancyGrid values (-1 unknown, 0 free, 100 occupied).

    Cells a ray passes through count as misses, the cell of its return as a hit; a
    cell is occupied when its hits are at least a quarter of its misses. No-return
    rays clear up to ``range_max`` (the SLAM node does the same)."""

    def __init__(self, bounds, resolution=0.05):
        self.resolution = float(resolution)
        self.origin = (float(bounds[0]), float(bounds[1]), 0.0)
        self.shape = (int(math.ceil((bounds[3] - bounds[1]) / resolution)),
                      int(math.ceil((bounds[2] - bounds[0]) / resolution)))
        self.hits = np.zeros(self.shape, np.int32)
        self.misses = np.zeros(self.shape, np.int32)

    def _cells(self, x, y):
        r = np.floor((y - self.origin[1]) / self.resolution).astype(int)
        c = np.floor((x - self.origin[0]) / self.resolution).astype(int)
        ok = (r >= 0) & (r < self.shape[0]) & (c >= 0) & (c < self.shape[1])
        return r[ok], c[ok]

    def integrate(self, pose, scan):
        """Adds one sweep ``scan`` taken at robot ``pose``."""
        lx, ly, yaw = scan.laser_pose(pose)
        ang = yaw + scan.angles
        r = scan.ranges
        hit = np.isfinite(r)
        reach = np.where(hit, r, scan.range_max)
        step = self.resolution * 0.5
        s = np.arange(step, scan.range_max, step)
        along = s[None, :] < (reach[:, None] - self.resolution * 0.7)
        px = lx + np.cos(ang)[:, None] * s[None, :]
        py = ly + np.sin(ang)[:, None] * s[None, :]
        fr, fc = self._cells(px[along], py[along])
        free = np.zeros(self.shape, bool)
        free[fr, fc] = True
        self.misses += free
        hr, hc = self._cells(lx + r[hit] * np.cos(ang[hit]), ly + r[hit] * np.sin(ang[hit]))
        occ = np.zeros(self.shape, bool)
        occ[hr, hc] = True
        self.hits += occ

    def data(self):
        """The grid as OccupancyGrid values (rows = y)."""
        out = np.full(self.shape, -1, np.int8)
        seen = (self.hits + self.misses) > 0
        out[seen] = 0
        out[(self.hits > 0) & (4 * self.hits >= self.misses)] = 100
        return out


def run_mission(world, mission, pose=None, t_max=1500.0, dt=0.025, map_period=1.0,
                mission_world=None, markers=True, robot=None, on_step=None):
    """Runs ``mission`` (a Mission or GotoMission) on a KinematicRobot in ``world``
    until it is finished or ``t_max`` s: the map is a :class:`RayMap` of what the laser
    saw, given every ``map_period`` s (the SLAM node's map_update_interval), markers
    come from :func:`visible_markers`; ``on_step(robot, mission)`` is called after each
    step. Returns (robot, raymap)."""
    robot = robot or KinematicRobot(world, pose if pose is not None else world.start, dt)
    raymap = RayMap((mission_world or world).bounds)
    next_map = 0.0
    while robot.t < t_max and not mission.finished:
        scan = robot.scan()
        if robot.t >= next_map:
            raymap.integrate(robot.pose, scan)
            mission.set_map(raymap.data(), raymap.resolution, raymap.origin, robot.t)
            next_map = robot.t + map_period
        elif int(robot.t / dt) % 8 == 0:
            raymap.integrate(robot.pose, scan)       # the SLAM node integrates ~5 Hz
        cmd = mission.step(robot.t, tuple(robot.pose), scan)
        if markers:
            for mk in visible_markers(world, robot.pose):
                mission.on_marker(robot.t, mk, robot.pose)
        robot.apply(cmd)
        if on_step is not None:
            on_step(robot, mission)
    return robot, raymap
