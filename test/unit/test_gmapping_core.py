"""gmapping library: pose algebra, parameters, motion model, weights and resampling."""
import math

import numpy as np
import pytest

from progetto_esame.slam import (
    GMappingParams,
    MotionModel,
    ParamError,
    compose,
    inverse,
    neff,
    normalize_log_weights,
    relative,
    systematic_resample,
    weight_entropy,
    wrap_angle,
)


def test_compose_inverse_relative_round_trip():
    rng = np.random.default_rng(3)
    p = rng.uniform(-5, 5, (50, 3))
    q = rng.uniform(-5, 5, (50, 3))
    assert np.allclose(compose(p, inverse(p)), 0, atol=1e-12)
    assert np.allclose(wrap_angle(compose(p, relative(p, q)) - q), 0, atol=1e-9)
    # a quarter turn then one metre forward ends at +y
    assert np.allclose(compose([0, 0, math.pi / 2], [1, 0, 0]), [0, 1, math.pi / 2])


def test_wrap_angle_range():
    a = wrap_angle(np.array([math.pi, -math.pi, 3 * math.pi, 7.0, -7.0]))
    assert np.all(a >= -math.pi) and np.all(a < math.pi)
    assert a[4] == pytest.approx(-7.0 + 2 * math.pi)


def test_params_defaults_are_slam_gmappings():
    p = GMappingParams()
    assert (p.particles, p.srr, p.srt, p.str, p.stt) == (30, 0.1, 0.2, 0.1, 0.2)
    assert (p.linearUpdate, p.angularUpdate, p.temporalUpdate) == (1.0, 0.5, -1.0)
    assert (p.sigma, p.kernelSize, p.lstep, p.astep, p.iterations) == (0.05, 1, 0.05, 0.05, 5)
    assert (p.lsigma, p.ogain, p.lskip, p.minimumScore) == (0.075, 3.0, 0, 0.0)
    assert (p.xmin, p.ymin, p.xmax, p.ymax, p.delta) == (-100, -100, 100, 100, 0.05)
    assert (p.resampleThreshold, p.occ_thresh) == (0.5, 0.25)
    assert p.maxRange is None and p.maxUrange is None
    # the extensions default off: gmapping's behaviour unless config/gmapping.yaml asks
    assert not p.clear_no_return and p.icp_iterations == 0
    assert p.odom_prior_xy == 0.0 and p.odom_prior_theta == 0.0
    assert p.validate() is p


@pytest.mark.parametrize('bad', [dict(particles=0), dict(particles=2.5), dict(srr=-0.1),
                                 dict(delta=0), dict(sigma=float('nan')), dict(xmax=-200),
                                 dict(occ_thresh=1.5), dict(maxUrange=-1), dict(kernelSize=-1),
                                 dict(lstep='big')])
def test_params_refuse_bad_values(bad):
    with pytest.raises(ParamError) as e:
        GMappingParams(**bad).validate()
    assert next(iter(bad)) in str(e.value)


@pytest.mark.parametrize('u, name', [((1.0, 0.0, 0.0), 'translation'),
                                     ((0.0, 0.0, 1.0), 'rotation'),
                                     ((0.4, -0.3, 0.6), 'both')])
def test_motion_model_sample_statistics(u, name):
    """Noise of 40000 samples of one increment: mean 0, standard deviations as documented."""
    srr, srt, str_, stt = 0.01, 0.02, 0.01, 0.02
    mm = MotionModel(srr, srt, str_, stt)
    rng = np.random.default_rng(7)
    start = np.array([2.0, -1.0, 0.7])
    odom_from = np.array([10.0, 5.0, -2.0])
    odom_to = compose(odom_from, u)
    poses = mm.sample(np.tile(start, (40000, 1)), odom_from, odom_to, rng)
    noise = relative(start, poses) - np.asarray(u)
    noise[:, 2] = wrap_angle(noise[:, 2])
    dx, dy, dth = (abs(v) for v in u)
    trans = math.hypot(dx, dy)
    # openslam_gmapping's motionmodel.cpp: str scales translation noise by rotation,
    # srt rotation noise by translation; the cross terms 0.3 srr scale with the other
    # axis' move
    expected = np.array([srr * dx + str_ * dth + 0.3 * srr * dy,
                         srr * dy + str_ * dth + 0.3 * srr * dx,
                         stt * dth + srt * trans])
    assert np.allclose(mm.sigmas(u), expected)
    assert np.allclose(noise.mean(axis=0), 0, atol=4 * expected / math.sqrt(40000) + 1e-12)
    assert np.allclose(noise.std(axis=0), expected, rtol=0.03), name
    # each term does what its name says: srr scales translation noise with translation...
    if name == 'translation':
        assert noise[:, 0].std() == pytest.approx(srr, rel=0.03)
        assert noise[:, 1].std() == pytest.approx(0.3 * srr, rel=0.03)
        assert noise[:, 2].std() == pytest.approx(srt, rel=0.03)
    if name == 'rotation':
        # a turn in place: no translation noise but str's
        assert noise[:, 0].std() == pytest.approx(str_, rel=0.03)
        assert noise[:, 1].std() == pytest.approx(str_, rel=0.03)
        assert noise[:, 2].std() == pytest.approx(stt, rel=0.03)


def test_motion_model_standing_still_draws_no_noise():
    """motionmodel.cpp: every term scales with the move, so a robot that did not move
    stays put (the former constant 0.3 srr moved it 3 cm per update with srr 0.1)."""
    mm = MotionModel(0.1, 0.2, 0.1, 0.2)
    assert np.allclose(mm.sigmas(np.zeros(3)), 0.0)
    a = np.array([1.0, 2.0, 0.3])
    out = mm.sample(np.tile([4.0, -1.0, 2.0], (100, 1)), a, a, np.random.default_rng(1))
    assert np.allclose(out, [4.0, -1.0, 2.0])
    # a 2 m step straight ahead: 0.2 m along, 0.06 m across (C++ draws the same)
    assert np.allclose(mm.sigmas(np.array([2.0, 0.0, 0.0])), [0.2, 0.06, 0.4])


def test_motion_model_no_noise_is_odometry():
    mm = MotionModel(0, 0, 0, 0)
    rng = np.random.default_rng(0)
    a, b = np.array([1.0, 2.0, 0.3]), np.array([1.5, 2.7, 1.3])
    out = mm.sample(np.array([[0.0, 0.0, 0.0], [5.0, 5.0, math.pi]]), a, b, rng)
    assert np.allclose(out[0], relative(a, b))
    assert np.allclose(out[1], compose([5.0, 5.0, math.pi], relative(a, b)))


def test_neff_and_normalisation():
    n = 80
    assert neff(np.full(n, 1.0 / n)) == pytest.approx(n)
    w = np.zeros(n)
    w[3] = 1.0
    assert neff(w) == pytest.approx(1.0)
    # gmapping's gain flattens log-likelihood differences
    log_w = np.zeros(n)
    log_w[0] = -240.0
    w_sharp = normalize_log_weights(log_w, 1.0)
    w_flat = normalize_log_weights(log_w, 1.0 / (3.0 * n))
    assert w_sharp.sum() == pytest.approx(1.0) and w_flat.sum() == pytest.approx(1.0)
    assert w_sharp[0] < 1e-100
    assert w_flat[0] / w_flat[1] == pytest.approx(math.exp(-1.0))
    assert neff(w_flat) > neff(w_sharp)
    assert weight_entropy(np.full(n, 1.0 / n)) == pytest.approx(math.log(n))
    assert weight_entropy(w) == pytest.approx(0.0)


def test_systematic_resampling_copies_in_proportion():
    rng = np.random.default_rng(11)
    w = np.array([0.5, 0.25, 0.125, 0.125, 0.0])
    n = len(w)
    for _ in range(50):
        idx = systematic_resample(w, rng)
        counts = np.bincount(idx, minlength=n)
        assert counts.sum() == n
        assert np.all(counts >= np.floor(n * w)) and np.all(counts <= np.ceil(n * w))
        assert counts[4] == 0                       # weight 0 is never drawn
        assert np.all(np.diff(idx) >= 0)            # pointers in order
