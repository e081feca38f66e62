"""Parameters of the odom and control nodes (one dataclass each, the report's values).

The wheel radius ``rho`` and separation ``D`` default to None: the node reads them
from the URDF (``~urdf``), so no robot dimension is copied here.
"""
import dataclasses
from typing import Optional

from ..common.params import require_int, require_number

__all__ = ['OdomParams', 'ControlNodeParams']


@dataclasses.dataclass
class OdomParams:
    """Private parameters of the odom node (config/odom.yaml comments them)."""
    urdf: str = ''                      # empty: the package's urdf/my_robot.urdf
    world: str = ''                     # the start pose's world file; empty: the package's
    rho: Optional[float] = None         # m; None: the URDF's
    D: Optional[float] = None           # m; None: the URDF's
    x0: Optional[float] = None          # start pose (m, rad); None: the world's start
    y0: Optional[float] = None
    yaw0: Optional[float] = None
    max_wheel_speed: float = 50.0       # rad/s: a faster angle change is an encoder jump
    publish_rate: float = 100.0         # Hz of sim time (0 = every reading)
    tf_rate: float = 40.0               # Hz of sim time (0 = every reading, < 0 = no tf)
    frame_id: str = 'odom'
    child_frame_id: str = 'base_link'
    left_joint: str = 'joint_left_wheel'
    right_joint: str = 'joint_right_wheel'
    var_xy0: float = 1e-6
    var_xy_per_m: float = 1e-5
    var_yaw0: float = 1e-6
    var_yaw_per_m: float = 1e-4
    var_yaw_per_rad: float = 1e-4
    var_v: float = 1e-6
    var_omega: float = 1e-5
    stats_period: float = 30.0          # s of sim time between statistics lines (0 = never)

    def validate(self) -> 'OdomParams':
        """ParamError naming the first value out of range."""
        for name in ('rho', 'D'):
            require_number(self, name, 0.0, 10.0, lo_open=True, allow_none=True)
        for name in ('x0', 'y0', 'yaw0'):
            require_number(self, name, allow_none=True)
        require_number(self, 'max_wheel_speed', 0.0, lo_open=True)
        require_number(self, 'publish_rate', 0.0, 1e5)
        require_number(self, 'tf_rate', hi=1e5)
        for name in ('var_xy0', 'var_xy_per_m', 'var_yaw0', 'var_yaw_per_m',
                     'var_yaw_per_rad', 'var_v', 'var_omega', 'stats_period'):
            require_number(self, name, 0.0)
        return self


@dataclasses.dataclass
class ControlNodeParams:
    """What the control node reads besides the law's :class:`ControlParams` (those are
    read by field name; ``~D`` is the wheel separation)."""
    urdf: str = ''
    planner_timeout: float = 0.5        # s of sim time without planner_msg: stop the robot
    odom_timeout: float = 0.5           # s of sim time without odometry: stop the robot
    watchdog_rate: float = 10.0         # Hz of sim time of the odometry watchdog
    base_frame: str = 'base_link'       # frame of the plotted twist and error
    stop_on_stay_still_message: bool = False  # true: stay_still zeroes the wheels when the
    #   planner message comes (not at the next odometry step, <= 10 ms later): faster by
    #   up to 10 ms, but the instant then depends on the CPU, not on the sim time
    queue: int = 1                      # odometry subscriber queue (1: act on the newest)
    # s of sim time after its scan's stamp the planner's command takes effect, read from
    # the planner's stamped twin (~cmd_stamped) instead of cmd_planner; 0: cmd_planner as
    # it arrives. Under the lockstep a fixed latency makes the command the control acts
    # on at each odometry step the same on any machine
    planner_latency: float = 0.0
    # true: the planner's stamped command (~cmd_stamped, progetto_esame/planner_stamped)
    #   by stamp, under the lockstep: at each odometry step t the newest stamped at or
    #   before t - planner_latency, waited for (condition variable, at most planner_wait
    #   wall s, then a warning and no waiting until the next command) until the control
    #   knows it has it; planner_latency must be at least the odometry period (0.01 s)
    #   so that the command waited for was published before the step (the scan at t
    #   itself goes out after it); false: cmd_planner as it arrives
    planner_stamped: bool = False
    planner_wait: float = 5.0

    def validate(self) -> 'ControlNodeParams':
        """ParamError naming the first value out of range."""
        require_number(self, 'planner_timeout', 0.0, lo_open=True)
        require_number(self, 'odom_timeout', 0.0, lo_open=True)
        require_number(self, 'watchdog_rate', 0.0, 1000.0, lo_open=True)
        require_int(self, 'queue', 1, 10000)
        require_number(self, 'planner_latency', 0.0, 1.0)
        require_number(self, 'planner_wait', 0.0, 600.0)
        return self
