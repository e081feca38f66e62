"""Odometry motion model: samples noisy copies of an odometry increment.

The increment u = (dx, dy, dtheta) between two odometry poses, in the frame of the
first, is perturbed with zero-mean Gaussian noise of standard deviations

    sigma_x     = srr |dx| + srt |dtheta| + 0.3 srr
    sigma_y     = srr |dy| + srt |dtheta| + 0.3 srr
    sigma_theta = stt |dtheta| + str sqrt(dx^2 + dy^2)

and composed onto each particle's pose. The terms follow slam_gmapping's documented
meaning (srr: translation from translation, srt: translation from rotation, str:
rotation from translation, stt: rotation from rotation); the small constant
0.3 srr is gmapping's, so a straight move still spreads the particles sideways.
gmapping draws this at every laser scan, which makes the total noise depend on the
laser rate; here it is drawn once per integrated scan, on the whole increment since
the previous one, so the parameters mean what they say per metre and per radian.
"""
import numpy as np

from ..common.geometry import compose, relative

__all__ = ['MotionModel']


class MotionModel:
    """Samples particle poses after an odometry increment (srr, srt, str, stt)."""

    def __init__(self, srr, srt, str_, stt):
        self.srr, self.srt, self.str, self.stt = float(srr), float(srt), float(str_), float(stt)

    def sigmas(self, u):
        """Standard deviations (x, y, theta) of the noise for increment ``u`` (3,)."""
        dx, dy, dth = (abs(float(v)) for v in u)
        sxy = 0.3 * self.srr
        trans = np.hypot(dx, dy)
        return np.array([self.srr * dx + self.srt * dth + sxy,
                         self.srr * dy + self.srt * dth + sxy,
                         self.stt * dth + self.str * trans])

    def sample(self, poses, odom_from, odom_to, rng):
        """New poses (N, 3): each of ``poses`` moved by a noisy copy of odom_from -> odom_to."""
        poses = np.asarray(poses, dtype=float)
        u = relative(odom_from, odom_to)
        noise = rng.normal(0.0, 1.0, poses.shape) * self.sigmas(u)
        return compose(poses, u + noise)
