"""bench/bench_slam_real.py's spread over seeds: how often ours beats C++, pair by pair."""
import importlib.util
import math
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
    assert len(t) == 7 and t[4] == ''
    aces = [c.strip() for c in t[2].strip('|').split('|')]
    assert aces[:4] == ['aces', '0', 'defaults', '3 / 2']
    assert aces[4] == '0.300 (0.200-0.400)' and aces[5] == '0.375 (0.250-0.500)'
    # all three under 0.5, only 0.2 under 0.25; all three over 0.4, none over 0.8
    assert aces[6] == '%.2f (p %.2f)' % (4 / 6, bench.p_value([0.2, 0.4, 0.3], [0.5, 0.25]))
    assert aces[9] == '%.2f (p %.2f)' % (3 / 6, bench.p_value([0.5, 0.6, 0.7], [0.4, 0.8]))
    csail = [c.strip() for c in t[3].strip('|').split('|')]
    assert csail[5] == '-' and csail[6] == 'nan (p nan)'    # no C++ run: no range, no pairs
    # the tally leaves the row without pairs out; three runs against two cannot give p < 0.05
    assert t[5].startswith('ATE: ours ahead on 1 of 1 rows, level on 0, behind on 0; with p < 0.05 '
                           'ahead on 0, behind on 0; over all rows ours better in 0.67 of the pairs (p ')
    assert t[6].startswith('precision: ours ahead on 0 of 1 rows, level on 1, behind on 0;')


def test_p_value_is_small_only_for_a_difference_seeds_rarely_give():
    # eight runs each, fully apart: the exact two-sided p is 2 / C(16, 8)
    a, b = [0.1 + 0.01 * i for i in range(8)], [0.5 + 0.01 * i for i in range(8)]
    assert bench.p_value(a, b) == pytest.approx(2 / 12870)
    assert bench.p_value(b, a) == pytest.approx(2 / 12870)
    # interleaved: no evidence either way
    assert bench.p_value(a[::2] + b[::2], a[1::2] + b[1::2]) > 0.5
    assert bench.p_value([], b) != bench.p_value([], b)     # NaN without runs


def test_the_tally_counts_a_row_ahead_with_p_under_0_05():
    key = ('orebro', 0, 'report')
    rows = [(key, 'ours', 0.1 + 0.01 * i, 0.6) for i in range(8)]
    rows += [(key, 'C++', 0.5 + 0.01 * i, 0.6) for i in range(8)]
    tally = bench.spread_table(rows).splitlines()[-2:]
    assert tally[0].startswith('ATE: ours ahead on 1 of 1 rows, level on 0, behind on 0; with p < 0.05 '
                               'ahead on 1, behind on 0; over all rows ours better in 1.00')
    assert tally[1].startswith('precision: ours ahead on 0 of 1 rows, level on 1,')


def test_pooled_better_weighs_every_row_and_tests_by_permutation_within_rows():
    apart = ([0.1 + 0.01 * i for i in range(8)], [0.5 + 0.01 * i for i in range(8)])
    mixed = ([0.1, 0.3, 0.5, 0.7], [0.2, 0.4, 0.6, 0.8])
    # three rows fully ahead: no permutation of 4000 comes as far from 0.5
    mean, p = bench.pooled_better([apart] * 3)
    assert mean == 1.0 and p == pytest.approx(1 / 4001)
    # higher is better for precision: the same runs read the other way
    assert bench.pooled_better([apart] * 3, lower=False)[0] == 0.0
    # one row ahead and one behind: level on the whole, and nothing to see
    mean, p = bench.pooled_better([apart, apart[::-1]])
    assert mean == 0.5 and p > 0.9
    # interleaved rows: near 0.5 and a large p; rows without runs are left out
    mean, p = bench.pooled_better([mixed, mixed, ([], [0.3])])
    assert mean == pytest.approx(10 / 16) and p > 0.3
    assert all(math.isnan(v) for v in bench.pooled_better([]))     # no pairs at all


def test_loop_closure_rows_get_their_own_tally():
    # --close_loops: the filter's row and the loop-closed row are both paired with
    # C++'s runs, and each variant's verdict is counted apart (not pooled together)
    rows = []
    for variant, ate in (('report', 0.5), ('report + loop closure', 0.1)):
        key = ('csail', 0, variant)
        rows += [(key, 'ours', ate + 0.01 * i, 0.6) for i in range(8)]
        rows += [(key, 'C++', 0.3 + 0.01 * i, 0.6) for i in range(8)]
    t = bench.spread_table(rows).splitlines()
    assert sum(line.startswith('| csail | 0 | report') for line in t) == 2
    tally = [line for line in t if line.startswith('ATE')]
    assert tally[0].startswith('ATE: ours ahead on 0 of 1 rows, level on 0, behind on 1')
    assert tally[1].startswith('ATE + loop closure: ours ahead on 1 of 1 rows, level on 0, '
                               'behind on 0')


def test_replay_summary_gives_the_back_ends_cpu_per_update_apart():
    line = ('slam_gmapping_replay: 1000 scans, 401 integrated (400 updates), 0 without '
            'transform; filter 75 ms CPU per update, whole run 40.0 s CPU (41.0 s wall), max '
            'RSS 300 MB; map m.yaml, trajectory t.csv; loop closure: 30 loop edges of 33 '
            "matched (120 tried, 60 matched again on the solution, 5 of them on the "
            "odometry's layout), 4 of the filter's steps left out (the odometry "
            'contradicts them), odometry error measured 0.010 m/m '
            '0.000 m/rad 0.0010 rad/m 0.010 rad/rad, 4.8 s CPU')
    r = bench.parse_replay_summary(line)
    assert (r['updates'], r['ms'], r['rss']) == (400, 75, 300)
    assert abs(r['lc_ms'] - 12.0) < 1e-9
    assert 'lc_ms' not in bench.parse_replay_summary(line.split('; loop closure')[0])


def test_the_bench_names_the_code_it_runs_and_whether_it_is_edited(tmp_path, monkeypatch):
    # the replays are children that import the code on disk: the header says which
    # package that is and whether its tree has uncommitted changes
    import subprocess
    src = tmp_path / 'src'
    (src / 'progetto_esame' / 'slam').mkdir(parents=True)
    for d in ('progetto_esame', 'progetto_esame/slam'):
        (src / d / '__init__.py').write_text('')
    (src / 'progetto_esame' / 'slam' / 'posegraph.py').write_text('X = 1\n')
    run = dict(cwd=tmp_path, check=True, capture_output=True)
    subprocess.run(['git', 'init', '-q'], **run)
    subprocess.run(['git', 'add', '.'], **run)
    subprocess.run(['git', '-c', 'user.email=t@t', '-c', 'user.name=t', 'commit', '-qm', 'x'], **run)
    monkeypatch.setenv('PYTHONPATH', str(src))
    line = bench.code_under_test()
    assert line.startswith('code under test: %s at ' % src) and 'uncommitted' not in line
    (src / 'progetto_esame' / 'slam' / 'posegraph.py').write_text('X = 2\n')
    assert bench.code_under_test().endswith(' with uncommitted changes')


def test_a_noise_other_than_the_converters_gets_its_own_bag(tmp_path):
    # --noise: carmen_to_bag's drift scaled; its bag is named apart from the default
    # one (which the C++ rows stand beside), and its odometry drifts further
    import csv
    data = bench.find_data()

    def final_drift(poses):
        rows = list(csv.DictReader(open(poses)))
        r = rows[-1]
        return math.hypot(float(r['odom_x']) - float(r['ref_x']),
                          float(r['odom_y']) - float(r['ref_y']))
    bag0, poses0 = bench.convert(data, str(tmp_path), 'orebro', 0)
    bag2, poses2 = bench.convert(data, str(tmp_path), 'orebro', 0,
                                 noise='0.04,0.04,0.002,0.02')
    assert os.path.basename(bag0) == 'orebro_s0.bag'
    assert os.path.basename(bag2) == 'orebro_s0_n0.04_0.04_0.002_0.02.bag'
    assert final_drift(poses2) > final_drift(poses0)
