"""gmapping in numpy: a Rao-Blackwellized particle-filter grid SLAM.

In the manner of Grisetti, Stachniss and Burgard, "Improved Techniques for Grid
Mapping with Rao-Blackwellized Particle Filters" (IEEE T-RO 2007) and of their
gmapping code's behaviour, with slam_gmapping's parameter names. No ROS here: the
node nodes/slam_gmapping feeds it scans and odometry poses from tf.
"""
from ..common.geometry import compose, inverse, relative, wrap_angle
from .grid import TILE, TiledGrids, Window
from .matcher import ScanMatcher
from .motion_model import MotionModel
from .params import GMappingParams, ParamError
from .processor import GridSlamProcessor, OccupancyMap
from .resampling import neff, normalize_log_weights, systematic_resample, weight_entropy
from .scan import LaserGeometry, PreparedScan, prepare_scan

__all__ = ['compose', 'inverse', 'relative', 'wrap_angle', 'TILE', 'TiledGrids', 'Window',
           'ScanMatcher', 'MotionModel', 'GMappingParams', 'ParamError',
           'GridSlamProcessor', 'OccupancyMap', 'neff', 'normalize_log_weights',
           'systematic_resample', 'weight_entropy', 'LaserGeometry', 'PreparedScan',
           'prepare_scan']
