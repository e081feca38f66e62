"""The slam_gmapping node's parameters: the filter's (GMappingParams) and the node's own.

One dataclass (the house's parameter policy, common/params.py) with slam_gmapping's
names and defaults; the replay tool reads the same one.
"""
from dataclasses import dataclass

from ..common.params import require_int, require_number
from .params import GMappingParams

__all__ = ['SlamNodeParams', 'strip_slash']


def strip_slash(frame_id: str) -> str:
    """A tf frame id without tf1's leading slash ('/odom' -> 'odom'), which tf2 refuses."""
    return frame_id.lstrip('/')


@dataclass
class SlamNodeParams(GMappingParams):
    """slam_gmapping's node parameters (frames, publishing) on top of the filter's."""
    base_frame: str = 'base_link'
    odom_frame: str = 'odom'
    map_frame: str = 'map'
    map_update_interval: float = 5.0        # s of scan time between /map publishes
    transform_publish_period: float = 0.05  # s between map -> odom broadcasts; 0: never
    tf_delay: float = -1.0                  # s the map -> odom stamp runs ahead; < 0: the period
    # lockstep (mission.launch): map -> odom once per scan answered, stamped with the
    # scan's stamp, before the ~lockstep answer, instead of the clock-driven broadcast
    # (whose stamps and values depend on when the timer fired): so a node looking it
    # up at a scan's stamp sees the same transform on any machine
    tf_per_scan: bool = False
    tf_timeout: float = 5.0                 # s of scan time a scan may wait for its odometry tf
    scan_queue: int = 100                   # scans waiting for tf or the filter (then dropped)
    throttle_scans: int = 1                 # use one scan in throttle_scans
    seed: int = -1                          # random seed; < 0: from the system

    def validate(self) -> 'SlamNodeParams':
        """Checks every value (the filter's too); raises ParamError naming the bad one."""
        super().validate()
        for name in ('base_frame', 'odom_frame', 'map_frame'):
            v = getattr(self, name)
            if not isinstance(v, str) or not strip_slash(v):
                from ..common.params import ParamError
                raise ParamError('%s must be a non-empty frame id, got %r' % (name, v))
            setattr(self, name, strip_slash(v))
        require_number(self, 'map_update_interval', 0.0)
        require_number(self, 'transform_publish_period', 0.0)
        require_number(self, 'tf_delay')
        require_number(self, 'tf_timeout', 0.0)
        require_int(self, 'scan_queue', 1)
        require_int(self, 'throttle_scans', 1)
        require_int(self, 'seed')
        return self
