"""slam_gmapping's parameters: the same names and the same defaults as ROS's node.

The report changes a dozen of them (config/gmapping.yaml holds its values); the
library takes a :class:`GMappingParams`, the node fills one from its private
parameters. Units: metres, radians, seconds.
"""
import math
from dataclasses import dataclass, fields
from typing import Optional

from ..common.params import ParamError

__all__ = ['GMappingParams', 'ParamError']


@dataclass
class GMappingParams:
    """The filter's parameters, named as slam_gmapping's private parameters."""
    particles: int = 30             # number of particles
    # odometry noise, standard deviations (see motion_model.py for the formula)
    srr: float = 0.1                # translation error per metre of translation
    # as C++ gmapping's motionmodel.cpp uses them (the ROS wiki's words swap them):
    srt: float = 0.2                # rotation error (rad) per metre of translation
    str: float = 0.1                # translation error (m) per radian of rotation
    stt: float = 0.2                # rotation error per radian of rotation
    # when a scan is integrated
    linearUpdate: float = 1.0       # m of travel since the last integrated scan
    angularUpdate: float = 0.5      # rad of rotation since the last integrated scan
    temporalUpdate: float = -1.0    # s since the last integrated scan; < 0: never
    resampleThreshold: float = 0.5  # resample when Neff < resampleThreshold * particles
    # laser ranges: None = from the first scan (range_max - 0.01), as slam_gmapping does
    maxRange: Optional[float] = None    # beams longer than this are dropped
    maxUrange: Optional[float] = None   # beams are used (matched, hits) up to this
    # scan matcher
    sigma: float = 0.05             # end point matching: score += exp(-d^2 / sigma)
    kernelSize: int = 1             # cells searched around each end point
    lstep: float = 0.05             # initial translation step of the hill climbing (m)
    astep: float = 0.05             # initial rotation step (rad)
    iterations: int = 5             # step halvings of the hill climbing
    lsigma: float = 0.075           # likelihood: log l += -d^2 / lsigma per beam
    ogain: float = 3.0              # weights = exp(log l / (ogain * particles)): smoothing
    lskip: int = 0                  # use one beam in (lskip + 1)
    minimumScore: float = 0.0       # below this match score the odometry pose is kept
    # map
    xmin: float = -100.0
    ymin: float = -100.0
    xmax: float = 100.0
    ymax: float = 100.0
    delta: float = 0.05             # cell size (m)
    occ_thresh: float = 0.25        # published occupied when hits / visits > occ_thresh
    # extensions (not in slam_gmapping), off by default so that the defaults are
    # gmapping's behaviour; config/gmapping.yaml turns them on for the mission (its
    # comments give the reasons and docs/slam.md the measurements):
    # beams with no return (+inf) clear free space up to min(range_max, maxUrange)
    # (slam_gmapping drops them)
    clear_no_return: bool = False
    # least-squares steps refining each matched pose after the climb (matcher.py)
    icp_iterations: int = 0
    # the odometry's word in those steps: stds (m, rad) of a Gaussian prior on the
    # pose the odometry predicts (the motion term of the improved proposal); 0: none
    odom_prior_xy: float = 0.0
    odom_prior_theta: float = 0.0
    # the likelihood counts a beam as a miss when the cell behind its matched wall
    # point, towards the laser, is occupied too (matcher.py; harmful on real data)
    free_cell_test: bool = False
    # the particles' own maps count free-space visits (a cell crossed by later beams
    # stops being occupied) and /map is the best particle's own map. gmapping's
    # particle maps hold end points only (slam_gmapping sets generateMap false) and
    # /map is ray-cast from the best particle's trajectory: that is the default
    particle_free_space: bool = False
    # the hill climb scores each end point against the closest mean hit point of the
    # occupied cells around it, as gmapping's code does (with it the climb is the
    # released C++'s to the millimetre, docs/slam.md), instead of against its own
    # cell's cached field (grid.py): level medians over random seeds on the real logs,
    # but 2 of its 20 runs on orebro and fhw diverged (none of the field's), for twice the CPU
    exact_score: bool = False

    def validate(self) -> 'GMappingParams':
        """Checks every value and returns self; raises ParamError naming the bad one."""
        def finite(name, lo=None, strict=False):
            v = getattr(self, name)
            if v is None or isinstance(v, bool) or not isinstance(v, (int, float)) \
                    or not math.isfinite(v):
                raise ParamError('%s must be a finite number, got %r' % (name, v))
            if lo is not None and (v < lo or (strict and v == lo)):
                raise ParamError('%s must be %s %g, got %r' % (name, '>' if strict else '>=', lo, v))
        for name in ('srr', 'srt', 'str', 'stt', 'linearUpdate', 'angularUpdate',
                     'minimumScore', 'resampleThreshold'):
            finite(name, 0.0)
        finite('temporalUpdate')
        for name in ('sigma', 'lstep', 'astep', 'lsigma', 'ogain', 'delta'):
            finite(name, 0.0, strict=True)
        for name in ('xmin', 'ymin', 'xmax', 'ymax'):
            finite(name)
        finite('occ_thresh', 0.0)
        finite('odom_prior_xy', 0.0)
        finite('odom_prior_theta', 0.0)
        if not 0.0 < self.occ_thresh < 1.0:
            raise ParamError('occ_thresh must be in (0, 1), got %r' % self.occ_thresh)
        for name in ('maxRange', 'maxUrange'):
            if getattr(self, name) is not None:
                finite(name, 0.0, strict=True)
        for name, lo in (('particles', 1), ('kernelSize', 0), ('iterations', 0), ('lskip', 0),
                         ('icp_iterations', 0)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < lo:
                raise ParamError('%s must be an integer >= %d, got %r' % (name, lo, v))
        if self.xmax <= self.xmin or self.ymax <= self.ymin:
            raise ParamError('need xmin < xmax and ymin < ymax, got x [%g, %g], y [%g, %g]'
                             % (self.xmin, self.xmax, self.ymin, self.ymax))
        return self

    @classmethod
    def names(cls) -> list:
        """The parameter names, in declaration order."""
        return [f.name for f in fields(cls)]
