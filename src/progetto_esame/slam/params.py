"""slam_gmapping's parameters: the same names and the same defaults as ROS's node.

The report changes a dozen of them (config/gmapping.yaml holds its values); the
library takes a :class:`GMappingParams`, the node fills one from its private
parameters. Units: metres, radians, seconds.
"""
import math
from dataclasses import dataclass, fields
from typing import Optional

__all__ = ['GMappingParams', 'ParamError']


class ParamError(ValueError):
    """A parameter has a value the filter cannot work with; the message names it."""


@dataclass
class GMappingParams:
    """The filter's parameters, named as slam_gmapping's private parameters."""
    particles: int = 30             # number of particles
    # odometry noise, standard deviations (see motion_model.py for the formula)
    srr: float = 0.1                # translation error per metre of translation
    srt: float = 0.2                # translation error (m) per radian of rotation
    str: float = 0.1                # rotation error (rad) per metre of translation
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
    # extensions (not in slam_gmapping):
    # beams with no return (+inf) clear free space up to min(range_max, maxUrange);
    # slam_gmapping drops them
    clear_no_return: bool = True
    # least-squares steps refining each matched pose after the climb (matcher.py);
    # 0: gmapping's climb alone
    icp_iterations: int = 10
    # the odometry's word in those steps: the pose the odometry predicts is a Gaussian
    # prior with these standard deviations (m, rad), the motion term of Grisetti et
    # al.'s improved proposal; it holds the pose where the scan says nothing (along
    # a corridor, on a cell-wide plateau of the score) and is outweighed where it
    # does. 0: that part left out. 0.005 m is what the report's motion model gives
    # one 0.5 m update (srr 0.01 m/m). A whole recorded mission replayed with 8 seeds
    # (before the likelihood's free-cell test, matcher.py): map precision mean 0.91,
    # worst 0.84 (0.02 m: mean 0.82, worst 0.66). A heading part fights the walls
    # when the encoders drift: 0.002 rad took the slip bench drive to 0.42 m off
    odom_prior_xy: float = 0.005
    odom_prior_theta: float = 0.0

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
    def names(cls):
        """The parameter names, in declaration order."""
        return [f.name for f in fields(cls)]
