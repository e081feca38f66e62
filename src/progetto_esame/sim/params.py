"""The sim_bridge node's parameters (one dataclass, the report's Gazebo values)."""
import dataclasses
from typing import Any, List, Optional

from ..common.params import ParamError, require_choice, require_int, require_number
from .lockstep import SyncSpec, parse_sync_topics
from .simulation import SimConfig

__all__ = ['SimBridgeParams']


@dataclasses.dataclass
class SimBridgeParams:
    """Private parameters of sim_bridge; defaults are the report's values (config/sim.yaml
    comments them). Rates are Hz of sim time, 0 = off; times in s."""
    world: str = ''                    # world yaml; empty: the package's config/world.yaml
    urdf: str = ''                     # empty: the package's urdf/my_robot.urdf
    x0: Optional[float] = None         # start pose; None: the world's start
    y0: Optional[float] = None
    yaw0: Optional[float] = None
    gui: bool = False
    real_time_factor: float = 1.0      # 1 = locked to real time, 0 = as fast as possible
    dt: float = 0.001
    solver_iterations: int = 50
    clock_rate: float = 100.0
    joint_states_rate: float = 1000.0
    joint_states_display_rate: float = 20.0
    laser_rate: float = 40.0
    camera_rate: float = 30.0
    ground_truth_rate: float = 100.0
    camera_width: int = 1280
    camera_height: int = 720
    camera_hfov: float = 1.39
    renderer: str = 'auto'
    camera_process: bool = True
    camera_latency: float = 0.1        # a frame is published this long (sim) after it was taken
    laser_noise_stddev: float = 0.01
    wheel_max_torque: float = 0.5
    max_wheel_speed: float = 30.0
    wheel_slip_stddev: float = 0.0
    wheel_slip_bias_stddev: float = 0.0
    seed: int = 0
    publish_world_frame: bool = True
    world_frame: str = 'world'
    map_frame: str = 'map'
    laser_frame: str = 'laser'
    camera_frame: str = 'camera_optical'
    base_frame: str = 'base_link'
    # lockstep (sim/lockstep.py): who the simulation waits for
    sync_topics: Any = dataclasses.field(default_factory=list)
    command_latency: float = 0.0       # s: a stamped wheel_speeds command applies this long
    #                                    after its odometry stamp (0: at the next step)
    sync_max_lag: float = 0.02         # s: default max_lag of a plain topic name
    sync_timeout: float = 5.0          # wall s without an answer: the node is gone
    startup_timeout: float = 60.0      # wall s to wait at t = 0 for the waited-for nodes
    startup_grace: float = 5.0         # wall s more for the optional ones, once the rest is up
    startup_subscribers: Any = dataclasses.field(default_factory=dict)  # topic -> count
    sync: List[SyncSpec] = dataclasses.field(default_factory=list, init=False)

    def validate(self) -> 'SimBridgeParams':
        """ParamError naming the first value out of range; parses ``sync_topics``."""
        for name in ('x0', 'y0', 'yaw0'):
            require_number(self, name, allow_none=True)
        require_number(self, 'real_time_factor', 0.0)
        require_number(self, 'dt', 1e-5, 0.1)
        require_int(self, 'solver_iterations', 1, 1000)
        for name in ('clock_rate', 'joint_states_rate', 'joint_states_display_rate',
                     'laser_rate', 'camera_rate', 'ground_truth_rate'):
            require_number(self, name, 0.0, 1e5)
        require_int(self, 'camera_width', 16, 8192)
        require_int(self, 'camera_height', 16, 8192)
        require_number(self, 'camera_hfov', 0.0, 3.14, lo_open=True)
        require_choice(self, 'renderer', ('auto', 'egl', 'tiny', 'none'))
        require_number(self, 'camera_latency', 0.0, 10.0)
        for name in ('laser_noise_stddev', 'wheel_slip_stddev', 'wheel_slip_bias_stddev'):
            require_number(self, name, 0.0, 1.0)
        require_number(self, 'wheel_max_torque', 0.0, 100.0, lo_open=True)
        require_number(self, 'max_wheel_speed', 0.0, 1e4, lo_open=True)
        require_int(self, 'seed', 0)
        require_number(self, 'command_latency', 0.0, 1.0)
        require_number(self, 'sync_max_lag', 0.0)
        require_number(self, 'sync_timeout', 0.0, lo_open=True)
        require_number(self, 'startup_timeout', 0.0)
        require_number(self, 'startup_grace', 0.0)
        try:
            self.sync = parse_sync_topics(self.sync_topics or [], self.sync_max_lag)
        except ValueError as e:
            raise ParamError(str(e))
        if not isinstance(self.startup_subscribers, dict) or not all(
                isinstance(k, str) and isinstance(v, int) and not isinstance(v, bool) and v >= 0
                for k, v in self.startup_subscribers.items()):
            raise ParamError('startup_subscribers must be {topic: count >= 0}, got %r'
                             % (self.startup_subscribers,))
        return self

    def sim_config(self) -> SimConfig:
        """The :class:`SimConfig` these parameters give."""
        cfg = SimConfig()
        for f in dataclasses.fields(SimConfig):
            if hasattr(self, f.name):
                setattr(cfg, f.name, getattr(self, f.name))
        return cfg
