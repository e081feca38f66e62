"""Odometry motion model: samples noisy copies of an odometry increment.

The increment u = (dx, dy, dtheta) between two odometry poses, in the frame of the
first, is perturbed with zero-mean Gaussian noise of standard deviations

    sigma_x     = srr |dx| + str |dtheta| + 0.3 srr |dy|
    sigma_y     = srr |dy| + str |dtheta| + 0.3 srr |dx|
    sigma_theta = stt |dtheta| + srt sqrt(dx^2 + dy^2)

and composed onto each particle's pose: openslam_gmapping's motionmodel.cpp
(drawFromMotion) term for term. Note which is which: there ``str`` scales the
translation noise by the rotation and ``srt`` the rotation noise by the translation,
the other way round from the ROS wiki's wording ("srt: odometry error in translation
as a function of rotation"); a yaml tuned for C++ slam_gmapping means the code's
behaviour, so this is what is implemented. The cross terms 0.3 srr |dy| and
0.3 srr |dx| are gmapping's too: a straight move of d metres spreads the particles
sideways by 0.3 srr d. (This port had a constant 0.3 srr metres there, whatever the
move: 3 cm per update with the default srr 0.1 along and across the travel even
when the robot only turned, and too little sideways spread on long steps: on
orebro's 2-3 m steps C++ draws 6-9 cm across, the constant 3 cm.)
The processor draws it at every laser scan on that scan's increment, integrated or
not, as gmapping's processScan does: n equal steps spread the particles sqrt(n) less
than one draw on their sum, so the noise an update sees depends on the laser rate,
and a yaml tuned for C++ means the same here (this port drew once per integrated
scan until session 6; docs/slam.md).
"""
import numpy as np

from ..common.geometry import compose, relative

__all__ = ['MotionModel']


class MotionModel:
    """Samples particle poses after an odometry increment (srr, srt, str, stt)."""

    def __init__(self, srr: float, srt: float, str_: float, stt: float) -> None:
        self.srr, self.srt, self.str, self.stt = float(srr), float(srt), float(str_), float(stt)

    def sigmas(self, u: np.ndarray) -> np.ndarray:
        """Standard deviations (x, y, theta) of the noise for increment ``u`` (3,)."""
        dx, dy, dth = (abs(float(v)) for v in u)
        sxy = 0.3 * self.srr
        trans = np.hypot(dx, dy)
        return np.array([self.srr * dx + self.str * dth + sxy * dy,
                         self.srr * dy + self.str * dth + sxy * dx,
                         self.stt * dth + self.srt * trans])

    def sample(self, poses: np.ndarray, odom_from: np.ndarray, odom_to: np.ndarray,
               rng: np.random.Generator) -> np.ndarray:
        """New poses (N, 3): each of ``poses`` moved by a noisy copy of odom_from -> odom_to."""
        return self.apply(poses, relative(odom_from, odom_to), rng)

    def apply(self, poses: np.ndarray, u: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """New poses (N, 3): each of ``poses`` moved by a noisy copy of increment ``u`` (3,)."""
        poses = np.asarray(poses, dtype=float)
        u = np.asarray(u, dtype=float)
        noise = rng.normal(0.0, 1.0, poses.shape) * self.sigmas(u)
        return compose(poses, u + noise)
