"""The shared geometry and the parameter policy."""
import math
from dataclasses import dataclass
from typing import Optional

import numpy as np
import pytest

from progetto_esame.common.geometry import (
    compose,
    inverse,
    point_segment_distance,
    quaternion_from_yaw,
    relative,
    wrap_angle,
    yaw_from_quaternion,
)
from progetto_esame.common.params import (
    MISSING,
    ParamError,
    fill_params,
    require_choice,
    require_int,
    require_number,
)


@pytest.mark.parametrize('a, want', [(0.0, 0.0), (math.pi, -math.pi), (-math.pi, -math.pi),
                                     (3 * math.pi, -math.pi), (7.0, 7.0 - 2 * math.pi),
                                     (-7.0, -7.0 + 2 * math.pi)])
def test_wrap_angle_is_half_open_minus_pi_to_pi(a, want):
    assert wrap_angle(a) == pytest.approx(want)
    assert isinstance(wrap_angle(a), float)
    assert np.allclose(wrap_angle(np.array([a, a])), want)


def test_quaternion_round_trip_and_pose_algebra():
    for yaw in (-3.0, -1.0, 0.0, 0.5, 3.1):
        assert yaw_from_quaternion(quaternion_from_yaw(yaw)) == pytest.approx(yaw)
    p, q = np.array([1.0, 2.0, 0.7]), np.array([-0.3, 0.4, -2.0])
    assert np.allclose(compose(p, inverse(p)), 0.0, atol=1e-12)
    assert np.allclose(compose(p, relative(p, q)), q)


def test_point_segment_distance():
    segs = [[0, 0, 2, 0], [5, 5, 5, 6]]
    assert point_segment_distance(1.0, 1.0, segs) == pytest.approx(1.0)      # above the middle
    assert point_segment_distance(-3.0, 4.0, segs) == pytest.approx(5.0)     # past an end
    d = point_segment_distance(np.array([1.0, 5.5]), np.array([-2.0, 5.5]), segs)
    assert np.allclose(d, [2.0, 0.5])
    assert point_segment_distance(3.0, 3.0, [[1, 1, 1, 1]]) == pytest.approx(math.hypot(2, 2))


@dataclass
class _Params:
    gain: float = 20.0
    count: int = 3
    flag: bool = False
    mode: str = 'a'
    limit: Optional[float] = None

    def validate(self):
        require_number(self, 'gain', 0.0, lo_open=True)
        require_int(self, 'count', 1, 10)
        require_choice(self, 'mode', ('a', 'b'))
        require_number(self, 'limit', 0.0, allow_none=True)
        return self


def test_fill_params_defaults_conversions_and_errors():
    assert fill_params(_Params, lambda n: MISSING) == _Params()
    given = {'gain': 4, 'count': 5.0, 'limit': 1}
    got = fill_params(_Params, lambda n: given.get(n, MISSING))
    assert (got.gain, got.count, got.limit) == (4.0, 5, 1.0)
    assert isinstance(got.gain, float) and isinstance(got.count, int)
    bad = [({'gain': 0.0}, 'gain must be a finite number > 0, got 0.0'),
           ({'gain': float('nan')}, 'gain'), ({'gain': 'x'}, 'gain must be a number'),
           ({'count': 2.5}, 'count must be an integer'), ({'count': 11}, '<= 10'),
           ({'flag': 1}, 'flag must be true or false'), ({'mode': 'c'}, "mode must be one of 'a', 'b'"),
           ({'gain': True}, 'gain must be a number')]
    for values, msg in bad:
        with pytest.raises(ParamError, match=msg.replace('(', r'\(')):
            fill_params(_Params, lambda n, v=values: v.get(n, MISSING))
