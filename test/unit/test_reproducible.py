"""Same input, same bits: the SLAM's results do not depend on the heap's layout.

numpy's SIMD transcendental loops (cos, sin, hypot, arctan2, ...) fall back to libm,
whose last bits differ, when a strided input's span may reach the output's memory
(common/reproducible.py); the same seed then gave runs 1 ULP apart depending on
where the allocator put the output (the determinism rostest failed on it in CI).
"""
import importlib
import inspect
import pkgutil
import types

import numpy as np
import pytest

import progetto_esame
from progetto_esame.common.reproducible import column, contiguous, hypot_xy
from progetto_esame.common.world import load_world
from progetto_esame.slam import GMappingParams, GridSlamProcessor, LaserGeometry, synthetic

#: numpy functions whose vectorised loop and libm fallback differ in the last bits here
TRANSCENDENTAL = ('sin', 'cos', 'tan', 'arcsin', 'arccos', 'arctan', 'arctan2', 'hypot',
                  'exp', 'exp2', 'expm1', 'log', 'log2', 'log10', 'log1p', 'power',
                  'sinh', 'cosh', 'tanh', 'arcsinh', 'arccosh', 'arctanh', 'cbrt')


def _strided(a) -> bool:
    return (isinstance(a, np.ndarray) and a.dtype.kind == 'f' and a.ndim > 0
            and contiguous(a) is not a)


@pytest.fixture
def strided_calls(monkeypatch):
    """Every call from the package's library modules of a TRANSCENDENTAL numpy function
    with a strided float array argument, as (function, file, line)."""
    calls = []

    def wrap(name, fn):
        def call(*args, **kwargs):
            if any(_strided(a) for a in list(args) + list(kwargs.values())):
                caller = inspect.stack()[1]
                calls.append((name, caller.filename.rsplit('progetto_esame/', 1)[-1],
                              caller.lineno))
            return fn(*args, **kwargs)
        return call

    class RecordingNumpy(types.ModuleType):
        def __getattr__(self, name):
            value = getattr(np, name)
            return wrap(name, value) if name in TRANSCENDENTAL else value

    proxy = RecordingNumpy('numpy')
    for info in pkgutil.walk_packages(progetto_esame.__path__, 'progetto_esame.'):
        if '.nodes.' in info.name or info.name.endswith('.msg') or info.name.endswith('.srv'):
            continue
        try:
            mod = importlib.import_module(info.name)
        except ImportError:                  # generated messages: not built here
            continue
        if getattr(mod, 'np', None) is np:
            monkeypatch.setattr(mod, 'np', proxy)
    return calls


def _drive(slam, world, route):
    """Feeds a synthetic drive to ``slam``; returns the odometry of its updates."""
    odometry = []
    for t, _, od, r in synthetic.drive(world, route, scale=(0.03, 0.01), drift=0.01,
                                       dt=0.2, seed=1):
        if slam.process_scan(r, od, t):
            odometry.append(od)
    return np.array(odometry)


def _filter(params=None, seed=1):
    slam = GridSlamProcessor(params or GMappingParams(particles=20, srr=0.01, srt=0.02,
                                                      str=0.01, stt=0.02, linearUpdate=0.4,
                                                      angularUpdate=0.4), seed=seed)
    slam.configure_laser(LaserGeometry.from_pose(synthetic.LASER_ANGLES, synthetic.LASER_X),
                         synthetic.RANGE_MIN, synthetic.RANGE_MAX)
    return slam


_ROUTE = [(6.0, 3.6), (9.0, 4.0), (9.0, 10.0), (5.0, 10.0), (5.0, 4.0), (9.0, 4.0)]


def test_column_and_contiguous_copy_only_what_is_strided():
    p = np.arange(12.0).reshape(4, 3)
    th = column(p, 2)
    assert th.flags.c_contiguous and np.array_equal(th, p[:, 2]) and th.base is None
    assert column(p[0], 2).shape == ()                      # one pose: a 0-d array
    assert contiguous(p) is p
    assert contiguous(p[:, :1]) is not p[:, :1]             # numpy calls it contiguous
    assert contiguous(p[:, :1]).strides == (8, 8)
    assert contiguous(np.float64(1.0)).shape == ()
    assert np.array_equal(hypot_xy(p), np.hypot(p[:, 0], p[:, 1]))


def test_an_input_that_ends_just_before_the_output_is_computed_alike():
    # the case the fallback catches: one buffer holding a pose array and, right after
    # it, the output. Given the view poses[:, 2] itself, 87 of these 138 cosines come
    # out 1 ULP off here (AVX512); through column() the input is a contiguous copy and
    # the result is the same wherever the output lies
    rng = np.random.default_rng(0)
    n = 23 * 6
    buf = np.empty(4 * n)
    poses = buf[:3 * n].reshape(n, 3)
    poses[:] = rng.uniform(-4.0, 4.0, (n, 3))
    after = buf[3 * n:]
    reference = np.cos(np.array(poses[:, 2]))
    np.cos(column(poses, 2), out=after)
    assert np.array_equal(after, reference)


@pytest.mark.parametrize('params', ['gmapping', 'mission'])
def test_the_slam_back_end_and_planner_give_numpy_contiguous_inputs(strided_calls, params):
    # the guard: the filter (gmapping's defaults, and the mission's config/gmapping.yaml
    # with its extensions: the ICP, the odometry prior), the offline loop closure and the
    # planner's path helpers pass no strided float array to numpy's transcendental
    # functions (before the fix: 6521 such calls on gmapping's defaults' drive, from
    # compose(), the matcher and the graph; with the mission's set the ICP's as well).
    # On the mission's own scans the matcher then gave the same particles to the bit
    # on every run of a process (before: the first run differed from the others)
    from progetto_esame.common.paths import package_path
    from progetto_esame.nodes.slam_gmapping_replay import close_trajectory_loops, load_params
    from progetto_esame.planning.global_planner import lookahead_point, path_length
    from progetto_esame.slam.posegraph import LoopClosureParams
    world = load_world()
    if params == 'mission':
        p, _ = load_params(package_path('config', 'gmapping.yaml'), use_master=False)
        p.particles = 20
        slam = _filter(p)
    else:
        slam = _filter()
    odometry = _drive(slam, world, _ROUTE)
    traj = slam.trajectory()
    for rematch in (False, True):
        close_trajectory_loops(slam, traj, odometry, LoopClosureParams(rematch=rematch))
    path = traj[:, 1:3]
    path_length(path)
    lookahead_point(path, path[3], 1.0)
    assert strided_calls == []
