"""bench/bench_slam_real.py's spread over seeds: how often ours beats C++, pair by pair."""
import importlib.util
import os

import pytest

_PATH = os.path.join(os.path.dirname(__file__), '..', '..', 'bench', 'bench_slam_real.py')
_spec = importlib.util.spec_from_file_location('bench_slam_real', _PATH)
bench = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(bench)


def test_prob_better_is_the_mann_whitney_fraction_of_pairs():
    assert bench.prob_better([0.1, 0.2], [0.3, 0.4]) == 1.0
    assert bench.prob_better([0.5, 0.6], [0.3, 0.4]) == 0.0
    # 0.1 beats both, 0.35 beats 0.4 only, 0.3 ties with 0.3 and beats 0.4: (2 + 1 + 1.5) / 6
    assert bench.prob_better([0.1, 0.35, 0.3], [0.3, 0.4]) == pytest.approx(4.5 / 6)
    assert bench.prob_better([0.9], [0.8], lower=False) == 1.0


def test_spread_table_has_one_row_per_case_with_medians_and_ranges():
    rows = [(('aces', 0, 'defaults'), 'ours', a, p) for a, p in ((0.2, 0.5), (0.4, 0.6), (0.3, 0.7))]
    rows += [(('aces', 0, 'defaults'), 'C++', a, p) for a, p in ((0.5, 0.4), (0.25, 0.8))]
    rows += [(('csail', 1, 'report'), 'ours', 0.1, 0.7)]
    t = bench.spread_table(rows).splitlines()
    assert len(t) == 4
    aces = [c.strip() for c in t[2].strip('|').split('|')]
    assert aces[:4] == ['aces', '0', 'defaults', '3 / 2']
    assert aces[4] == '0.300 (0.200-0.400)' and aces[5] == '0.375 (0.250-0.500)'
    assert aces[6] == '%.2f' % (4 / 6)        # all three under 0.5, only 0.2 under 0.25
    assert aces[9] == '%.2f' % (3 / 6)        # all three over 0.4, none over 0.8
    csail = [c.strip() for c in t[3].strip('|').split('|')]
    assert csail[5] == '-' and csail[6] == 'nan'    # no C++ run: no range, no pairs
