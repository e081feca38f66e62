#!/usr/bin/env python3
"""Benchmark of slam_gmapping on real laser data, beside C++ slam_gmapping's figures.

For every data set of ../shared/data/slam (the CARMEN logs converted by
../shared/tools/carmen_to_bag.py with drifting odometry, one bag per seed; the
turtlebot bag as shipped) and every parameter set (``defaults``: nothing set, as
C++'s "defaults"; ``report``: config/gmapping_report.yaml, the report's values with
the extensions off, exactly what C++'s "p80" rows ran; ``mission``:
config/gmapping.yaml, the report's values plus the extensions the simulator mission
turns on, beside the same C++ "p80" row; a simulator fit, not for drifting real
odometry: the table says so under it), runs ``slam_gmapping_replay`` in its own
process (filter ``--seed`` from ``--filter_seeds``, default 0 as C++'s rows; its own
process, so its peak memory is its own)
and scores the map and the best particle's trajectory with
../shared/tools/slam_score.py. Prints one table row per run: updates, filter CPU ms
per update, max RSS of the process, map precision / recall (known), ATE RMS / max of
the trajectory, the raw odometry's ATE, and C++'s row for the same data set and
parameters (read from the data README, seed 0 bags) beside it. Seeds are the outer
loop (every data set at seed 0 first), and each row is also appended as JSON to
``--jsonl`` so that an interrupted run keeps what it measured.

The full table is long (freiburg-079 alone has 4791 scans): ``--datasets orebro
aces``, ``--seeds 0``, ``--params defaults``, ``--max_scans N`` select a subset;
``--work DIR`` keeps the converted bags and outputs for the next run.
``--odometry corrected|raw`` converts the logs with carmen_to_bag.py's other odometry
modes (the reference itself; the logs' own ODOM lines) instead of the seeded drift:
one bag per log, no C++ figures beside them (docs/slam.md, session 13).

``--gmapping_ref BIN`` adds, under each of our rows, C++ gmapping's row measured in
the same run on the same input: BIN is a build of openslam_gmapping (not part of this
project, nothing of it is committed) driven as slam_gmapping feeds it, which reads
the scans and odometry poses this bench exports from the bag (``export_scans``:
``LASER n angle_min angle_increment range_min range_max lx ly lyaw`` then one
``SCAN stamp x y theta r0 .. r(n-1)`` line per scan, the odometry pose of the base
frame as the replay looks it up) and takes the same parameters and filter seed
(``BIN DUMP --seed N --set name=value ... --trajectory CSV``, printing ``updates N,
filter CPU ms/update X, max RSS MB Y``). Its trajectory's map is drawn as
slam_gmapping's updateMap draws it (``slam.map_from_trajectory``, the code that draws
ours) and scored by the same slam_score.py. ``--gmapping_ref_args "..."`` adds
arguments to BIN's command, ``{seed}`` standing for the filter seed: slam_gmapping's
seed does not reach the draws (it seeds srand, gmapping draws from drand48), so a
spread of C++ over seeds needs a build that can seed drand48.

The replay runs with ``--close_loops`` (the offline pose graph of
``slam/posegraph.py``): under each of our rows, the same run after loop closure
(``params + loop closure``), both scored, its ms/update column the filter's plus the
back end's CPU spread over the updates; with several filter seeds the spread table
pairs each with C++ and tallies them apart (``--close_loops no``: the filter's rows
only, the replay exactly as C++'s).

The last column is the ceiling of the map precision: the precision of the map drawn
the same way from the same integrated scans at their reference poses (a perfect
trajectory), once per data set, bag seed and parameter set (``--ceiling no``: not).
Single-scan returns, moving people and walls seen only beyond the reference's 25 m
keep it under 1: a SLAM trajectory can only come close to it.

With more than one filter seed the table is followed by the spread over them for
each data set, bag seed and parameter set: the median and range of the ATE RMS and
the map precision of ours and of C++, and how often ours is better, over every pair
of one run of each (ATE lower, precision higher; ties count half): 0.5 is level;
beside it the two-sided p of the Mann-Whitney U test (scipy), the chance of a
difference that large between two filters that are the same but for their seeds;
under the table, on how many rows ours is ahead and behind, and with p < 0.05, and
the mean of "ours better" over all rows with the p of a permutation test stratified
by row (``pooled_better``): the whole table's verdict.

Run from a sourced workspace: /usr/bin/python3 bench/bench_slam_real.py
"""
import argparse
import json
import os
import re
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)


def _shared(*parts: str) -> str:
    """../shared/PARTS beside a clone (ROOT/..) or a worktree (ROOT/../..), else /work/shared."""
    for base in (os.path.join(ROOT, '..'), os.path.join(ROOT, '..', '..'), '/work'):
        cand = os.path.join(base, 'shared', *parts)
        if os.path.isdir(cand):
            return os.path.abspath(cand)
    return os.path.join('/work', 'shared', *parts)


DATA = os.environ.get('SLAM_DATA', _shared('data', 'slam'))
TOOLS = os.environ.get('SLAM_TOOLS', _shared('tools'))
CARMEN = ['orebro', 'aces', 'csail', 'fhw', 'freiburg-079']
TURTLEBOT = 'turtlebot'
PARAMS = {'defaults': None, 'report': os.path.join(ROOT, 'config', 'gmapping_report.yaml'),
          'mission': os.path.join(ROOT, 'config', 'gmapping.yaml')}
# which of C++'s rows (data README) each parameter set is compared with
CPP_ROW = {'defaults': 'defaults', 'report': 'p80', 'mission': 'p80'}
# printed under the table when the mission's yaml ran (docs/slam.md has the measurements)
MISSION_NOTE = ('mission = config/gmapping.yaml, the simulator mission\'s fit: an odometry '
                'prior of 5 mm per update (the simulator\'s encoders hardly drift), the '
                'free-cell test (thin exact walls), 10 ICP steps, free space in the particle '
                'maps. Not for real data with drifting odometry: use gmapping\'s defaults or '
                'config/gmapping_report.yaml there; its rows are beside C++\'s p80 for '
                'reference, not as a target.')
PY = '/usr/bin/python3'
# the slam_gmapping parameters a C++ reference run takes from the same yaml. Not the
# map's initial bounds: released gmapping takes its free cell at world2map(pfree -
# phit), which adds the map's half size minus its centre, so the report's bounds
# (-1..15 m) would make C++ test a cell 1.4 m away (at slam_gmapping's default
# +-100 m, and in the data README's p80 list, it is 100 m away and does nothing)
GMAPPING_NAMES = ('particles', 'srr', 'srt', 'str', 'stt', 'linearUpdate', 'angularUpdate',
                  'temporalUpdate', 'resampleThreshold', 'minimumScore', 'maxUrange',
                  'maxRange', 'sigma', 'kernelSize', 'lstep', 'astep', 'iterations', 'lsigma',
                  'ogain', 'lskip', 'delta')


def find_data() -> str:
    """The shared data folder (SLAM_DATA, or ../shared/data/slam from a worktree or clone)."""
    for cand in (DATA, '/work/shared/data/slam'):
        if os.path.isdir(cand):
            return os.path.abspath(cand)
    sys.exit('no data folder: set SLAM_DATA')


def cpp_rows(readme: str) -> dict:
    """C++ slam_gmapping's figures from the data README's table, by (data set, params)."""
    rows = {}
    with open(readme) as f:
        for line in f:
            cells = [c.strip() for c in line.strip().strip('|').split('|')]
            if len(cells) == 9 and cells[1] in CPP_ROW.values() and cells[2].isdigit():
                rows[(cells[0], cells[1])] = {
                    'updates': cells[2], 'ms': cells[3], 'rss': cells[4], 'precision': cells[5],
                    'recall': cells[6], 'ate': cells[7], 'odom_ate': cells[8]}
    return rows


def convert(data: str, work: str, name: str, seed: int, odometry: str = 'noisy',
            noise: str = None):
    """(bag, poses CSV) of a CARMEN log converted with ``seed`` and carmen_to_bag's
    ``--odometry`` mode (noisy: the reference with seeded drift, the C++ rows' input;
    corrected: the reference itself; raw: the log's ODOM lines), cached in ``work``.
    ``noise``: carmen_to_bag's ``--noise`` (None: its default, the C++ rows' drift)."""
    tag = '%s_s%d' % (name, seed) if odometry == 'noisy' else '%s_%s' % (name, odometry)
    if noise is not None and odometry == 'noisy':
        tag += '_n' + noise.replace(',', '_')
    bag = os.path.join(work, tag + '.bag')
    poses = os.path.join(work, tag + '_poses.csv')
    if not (os.path.exists(bag) and os.path.exists(poses)):
        subprocess.run([PY, os.path.join(TOOLS, 'carmen_to_bag.py'),
                        os.path.join(data, '%s-corrected.log.gz' % name), bag,
                        '--poses', poses, '--seed', str(seed), '--odometry', odometry]
                       + (['--noise', noise] if noise is not None else []),
                       check=True, stdout=subprocess.DEVNULL)
    return bag, poses


def run_replay(bag: str, params, prefix: str, max_scans: int, filter_seed: int = 0,
               close_loops: bool = False) -> dict:
    """Runs slam_gmapping_replay in a child process; its summary and max RSS (MB).
    With ``close_loops`` the filter's own map and trajectory go to PREFIX_raw, the
    loop-closed ones to PREFIX."""
    cmd = [PY, os.path.join(ROOT, 'nodes', 'slam_gmapping_replay'), '--bag_filename', bag,
           '--scan_topic', '/scan', '--seed', str(filter_seed), '--map_file', prefix,
           '--trajectory_file', prefix + '_trajectory.csv', '--no_master',
           '--max_scans', str(max_scans)]
    if params:
        cmd += ['--params', params]
    if close_loops:
        cmd += ['--close_loops', '--raw_map_file', prefix + '_raw']
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    out, _ = proc.communicate()
    line = [s for s in out.splitlines() if 'integrated' in s]
    r = {'ok': proc.returncode == 0 and bool(line), 'line': line[-1] if line else out[-300:]}
    if r['ok']:
        r.update(parse_replay_summary(r['line']))
    return r


def parse_replay_summary(line: str) -> dict:
    """Updates, filter CPU ms per update, max RSS MB and, after ``--close_loops``, the
    back end's CPU in ms per update (``lc_ms``) from slam_gmapping_replay's summary line."""
    m = re.search(r'\((\d+) updates\).*filter (\d+) ms CPU per update.*max RSS (\d+) MB', line)
    r = {'updates': int(m.group(1)), 'ms': int(m.group(2)), 'rss': int(m.group(3))}
    lc = re.search(r'loop closure:.*, ([\d.]+) s CPU', line)
    if lc:
        r['lc_ms'] = 1000.0 * float(lc.group(1)) / max(1, r['updates'])
    return r


def export_scans(bag: str, dump: str) -> None:
    """Writes the bag's scans with the odometry pose the replay feeds the filter (the
    text format of the module docstring), for a C++ reference run on the same input."""
    import math

    import rosbag

    from progetto_esame.nodes.slam_gmapping_replay import bag_scans, load_params
    frames, _ = load_params(None, use_master=False)
    n = None
    with rosbag.Bag(bag) as b, open(dump + '.part', 'w') as f:
        for msg, odom, laser in bag_scans(b, frames, '/scan', {}, log=lambda s: None):
            if laser is not None:
                (tr, rot), n = laser, len(msg.ranges)
                f.write('LASER %d %.9f %.9f %.6f %.6f %.6f %.6f %.9f\n' % (
                    n, msg.angle_min, msg.angle_increment, msg.range_min, msg.range_max,
                    tr.x, tr.y, math.atan2(rot[1, 0], rot[0, 0])))
            if len(msg.ranges) != n:
                continue
            f.write('SCAN %.6f %.6f %.6f %.9f %s\n' % (
                msg.header.stamp.to_sec(), odom[0], odom[1], odom[2],
                ' '.join(('%.4f' % r) if math.isfinite(r) else ('inf' if r > 0 else 'nan')
                         for r in msg.ranges)))
    os.replace(dump + '.part', dump)


def read_dump(dump: str):
    """(laser header fields, {stamp: ranges}) of an ``export_scans`` file."""
    import numpy as np
    scans = {}
    with open(dump) as f:
        head = f.readline().split()
        for line in f:
            v = line.split()
            scans[round(float(v[1]), 6)] = np.array(v[5:], dtype=float)
    return head, scans


def run_reference(binary: str, dump: str, params, prefix: str, filter_seed: int,
                  extra=()) -> dict:
    """C++ gmapping (``binary``, with arguments ``extra``) over ``dump`` with the yaml's
    slam_gmapping parameters; its summary, trajectory and the map drawn from it
    (``prefix``.yaml)."""
    import numpy as np
    values = yaml_values(params)
    cmd = [binary, dump, '--seed', str(filter_seed), '--trajectory', prefix + '_trajectory.csv']
    cmd += list(extra)
    for k in GMAPPING_NAMES:
        if k in values:
            cmd += ['--set', '%s=%s' % (k, values[k])]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    m = re.search(r'updates (\d+), filter CPU ms/update ([\d.]+), max RSS MB ([\d.]+)',
                  proc.stdout)
    if proc.returncode != 0 or not m:
        return {'ok': False, 'line': (proc.stdout + proc.stderr)[-300:]}
    traj = np.loadtxt(prefix + '_trajectory.csv', delimiter=',', skiprows=1, ndmin=2)
    draw_map(dump, values, traj, prefix)
    return {'ok': True, 'updates': int(m.group(1)), 'ms': float(m.group(2)),
            'rss': float(m.group(3))}


def draw_map(dump: str, values: dict, traj, prefix: str) -> None:
    """Draws the map of trajectory ``traj`` (rows stamp, x, y, theta) from ``dump``'s scans
    as slam_gmapping's updateMap does (``slam.map_from_trajectory``, the code that draws
    ours) with the yaml ``values``, and saves it as ``prefix``.yaml / .pgm."""
    import numpy as np

    from progetto_esame.common.map_io import MapData, save_map
    from progetto_esame.slam import LaserGeometry
    from progetto_esame.slam.params import GMappingParams
    from progetto_esame.slam.processor import map_from_trajectory
    head, scans = read_dump(dump)
    n, amin, ainc, rmin, rmax, lx, ly, lyaw = (float(v) for v in head[1:])
    gp = GMappingParams(**{k: v for k, v in values.items()
                           if k in GMappingParams.__dataclass_fields__}).validate()
    geom = LaserGeometry.from_pose(amin + ainc * np.arange(int(n)), lx, ly, lyaw)
    occ = map_from_trajectory(gp, geom, rmin, rmax, traj[:, 1:4],
                              [scans[round(t, 6)] for t in traj[:, 0]])
    folder, name = os.path.split(os.path.abspath(prefix))
    save_map(folder, name, MapData(occ.data, occ.resolution, (occ.origin[0], occ.origin[1], 0.0)))


def yaml_values(params) -> dict:
    """The parameters of the yaml file ``params`` (None: none, gmapping's defaults)."""
    import yaml
    if not params:
        return {}
    with open(params) as f:
        return yaml.safe_load(f) or {}


def scans_dump(bag: str, work: str) -> str:
    """The ``export_scans`` file of ``bag`` in ``work``, written on first use."""
    dump = os.path.join(work, os.path.basename(bag) + '.scans')
    if not os.path.exists(dump):
        export_scans(bag, dump)
    return dump


def reference_precision(bag: str, poses: str, dump: str, params, trajectory: str,
                        prefix: str) -> float:
    """Precision of the map drawn, as ours, at the reference poses of the scans of
    ``trajectory`` (a run's CSV: its integrated scans) with the yaml ``params``: what a
    perfect trajectory would score, the ceiling of the map precision on that data set."""
    import csv

    import numpy as np
    with open(poses) as f:
        rows = list(csv.DictReader(f))
    cs = np.array([float(r['stamp']) for r in rows])
    ref = np.array([[float(r[k]) for k in ('ref_x', 'ref_y', 'ref_theta')] for r in rows])
    stamps = np.loadtxt(trajectory, delimiter=',', skiprows=1, ndmin=2)[:, 0]
    nearest = np.abs(cs[None, :] - stamps[:, None]).argmin(1)
    traj = np.column_stack([stamps, ref[nearest]])
    np.savetxt(prefix + '_trajectory.csv', traj, delimiter=',', header='stamp,x,y,theta',
               comments='', fmt='%.6f')
    draw_map(dump, yaml_values(params), traj, prefix)
    return score(bag, poses, prefix).get('precision', float('nan'))


def score(bag: str, poses: str, prefix: str) -> dict:
    """slam_score.py's figures for a map and trajectory."""
    out = subprocess.run([PY, os.path.join(TOOLS, 'slam_score.py'), '--bag', bag, '--poses',
                          poses, '--map', prefix + '.yaml', '--trajectory',
                          prefix + '_trajectory.csv'], capture_output=True, text=True).stdout
    try:
        return json.loads(out[out.index('{'):])
    except ValueError:
        return {}


def prob_better(ours, theirs, lower=True) -> float:
    """How often one of ``ours`` beats one of ``theirs`` over every pair (ties half):
    the Mann-Whitney U statistic over the number of pairs; 0.5 is level."""
    import numpy as np
    o, t = np.asarray(ours, float), np.asarray(theirs, float)
    if o.size == 0 or t.size == 0:
        return float('nan')
    d = (t[None, :] - o[:, None]) if lower else (o[:, None] - t[None, :])
    return float(np.mean((d > 0) + 0.5 * (d == 0)))


def p_value(ours, theirs) -> float:
    """Two-sided p of the Mann-Whitney U test that ``ours`` and ``theirs`` come from one
    distribution (exact for small samples without ties): how likely a ``prob_better``
    this far from 0.5 is by the luck of the seeds alone; NaN with an empty side."""
    from scipy.stats import mannwhitneyu
    if len(ours) == 0 or len(theirs) == 0:
        return float('nan')
    return float(mannwhitneyu(list(ours), list(theirs), alternative='two-sided').pvalue)


def pooled_better(groups, lower=True, permutations=4000, seed=0):
    """(mean of ``prob_better`` over ``groups``, two-sided p): ``groups`` holds one
    (ours, theirs) pair of run lists per row. The p comes from a permutation test
    stratified by row (runs shuffled between the filters within each row only, as
    rows differ in scale): how often seeds alone put the mean this far from 0.5."""
    import numpy as np
    groups = [(np.asarray(o, float), np.asarray(t, float)) for o, t in groups
              if len(o) and len(t)]
    if not groups:
        return float('nan'), float('nan')
    observed = float(np.mean([prob_better(o, t, lower) for o, t in groups]))
    rng = np.random.default_rng(seed)
    pooled = [(np.concatenate([o, t]), len(o)) for o, t in groups]
    hits = 0
    for _ in range(permutations):
        m = 0.0
        for v, n in pooled:
            v = rng.permutation(v)
            m += prob_better(v[:n], v[n:], lower)
        hits += abs(m / len(pooled) - 0.5) >= abs(observed - 0.5) - 1e-12
    return observed, (hits + 1) / (permutations + 1)


def spread_table(results) -> str:
    """Markdown table of the spread over filter seeds: ``results`` holds
    ((data set, bag seed, params), who, ATE RMS m, precision) per run."""
    import numpy as np

    def cell(v):
        v = np.asarray([x for x in v if x is not None], dtype=float)
        if len(v) == 0:
            return '-'
        return '%.3f (%.3f-%.3f)' % (np.median(v), v.min(), v.max())
    tally, runs = {}, {}                     # per (figure, our variant): rows, runs

    def better(what, o, t, lower=True):
        pb, pv = prob_better(o, t, lower), p_value(o, t)
        if pb == pb:
            tally.setdefault(what, []).append((pb, pv))
            runs.setdefault(what, []).append((o, t))
        return '%.2f (p %.2f)' % (pb, pv)
    lines = ['| data set | bag seed | params | runs ours / C++ | ATE RMS m: ours median (range) '
             '| C++ | ours better (p) | precision: ours | C++ | ours better (p) |',
             '|' + '---|' * 10]
    for key in sorted({k for k, *_ in results}, key=lambda k: (str(k[0]), k[1], str(k[2]))):
        ours = [r for r in results if r[0] == key and r[1] == 'ours']
        cpp = [r for r in results if r[0] == key and r[1] == 'C++']
        variant = ' + loop closure' if key[2].endswith(' + loop closure') else ''
        pa = better(('ATE', variant), [r[2] for r in ours], [r[2] for r in cpp])
        pp = better(('precision', variant), [r[3] for r in ours if r[3] is not None],
                    [r[3] for r in cpp if r[3] is not None], lower=False)
        lines.append('| %s | %d | %s | %d / %d | %s | %s | %s | %s | %s | %s |' % (
            key[0], key[1], key[2], len(ours), len(cpp), cell(r[2] for r in ours),
            cell(r[2] for r in cpp), pa, cell(r[3] for r in ours), cell(r[3] for r in cpp), pp))
    lines.append('')
    for (what, variant), rows in sorted(tally.items(), key=lambda kv: (kv[0][1], kv[0][0] != 'ATE')):
        lines.append('%s%s: ours ahead on %d of %d rows, level on %d, behind on %d; with p < 0.05 '
                     'ahead on %d, behind on %d' % (
                         what, variant, sum(b > 0.5 for b, _ in rows), len(rows),
                         sum(b == 0.5 for b, _ in rows), sum(b < 0.5 for b, _ in rows),
                         sum(b > 0.5 and v < 0.05 for b, v in rows),
                         sum(b < 0.5 and v < 0.05 for b, v in rows)))
        mean, pv = pooled_better(runs[(what, variant)], lower=what == 'ATE')
        lines[-1] += '; over all rows ours better in %.2f of the pairs (p %.3f)' % (mean, pv)
    return '\n'.join(lines)


def code_under_test() -> str:
    """One line naming the package the replays import and its git commit (+ 'with
    uncommitted changes'): each replay is a child process that imports the code on
    disk when it starts, so a bench run beside an edited tree mixes versions."""
    pkg = subprocess.run([PY, '-c', 'import os, progetto_esame.slam.posegraph as m; print('
                          'os.path.dirname(os.path.dirname(os.path.dirname(m.__file__))))'],
                         capture_output=True, text=True).stdout.strip()
    git = ['git', '-C', pkg or ROOT]
    rev = subprocess.run(git + ['rev-parse', '--short', 'HEAD'], capture_output=True,
                         text=True).stdout.strip() or 'unknown commit'
    dirty = subprocess.run(git + ['status', '--porcelain', '--untracked-files=no', '--', '.'],
                           capture_output=True, text=True).stdout.strip()
    return 'code under test: %s at %s%s' % (pkg or '(not importable)', rev,
                                            ' with uncommitted changes' if dirty else '')


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--datasets', nargs='+', default=CARMEN + [TURTLEBOT])
    ap.add_argument('--seeds', nargs='+', type=int, default=[0, 1, 2])
    ap.add_argument('--params', nargs='+', default=list(PARAMS), choices=list(PARAMS))
    ap.add_argument('--filter_seeds', nargs='+', type=int, default=[0],
                    help="the filter's random seeds (replay --seed); the data README's C++ "
                         "figures stand beside seed 0 only")
    ap.add_argument('--max_scans', type=int, default=0, help='first N scans only (0: all)')
    ap.add_argument('--odometry', default='noisy', choices=['noisy', 'corrected', 'raw'],
                    help="carmen_to_bag.py's odometry: noisy (default; seeded drift, C++'s "
                         "input), corrected (the reference itself), raw (the logs' ODOM "
                         "lines: in these logs the reference again, sampled at other times). "
                         "Not noisy: one bag per log (--seeds' first), no C++ figures")
    ap.add_argument('--noise', default=None,
                    help="carmen_to_bag.py's --noise with --odometry noisy (per-step std of "
                         "the translation and rotation scales, heading drift per m, scale "
                         "bias; default its own 0.02,0.02,0.001,0.01): a drift unlike the C++ "
                         "rows' input, so no C++ figures beside it")
    ap.add_argument('--work', default='/tmp/bench_slam_real')
    ap.add_argument('--jsonl', default=None, help='append each row as JSON here')
    ap.add_argument('--gmapping_ref', default=None,
                    help='a C++ gmapping reference binary: its row in the same run (see above)')
    ap.add_argument('--gmapping_ref_args', default='',
                    help='more arguments for BIN, {seed} for the filter seed')
    ap.add_argument('--ours', default='yes', choices=['yes', 'no'],
                    help='no: the C++ reference rows only')
    ap.add_argument('--close_loops', nargs='?', const='yes', default='yes', choices=['yes', 'no'],
                    help="yes (default): replay --close_loops, under each of our rows the "
                         "same run after the offline loop closure")
    ap.add_argument('--ceiling', default='yes', choices=['yes', 'no'],
                    help='yes: the precision of the map drawn at the reference poses, once '
                         'per data set, bag seed and parameter set (last column)')
    a = ap.parse_args()
    data = find_data()
    os.makedirs(a.work, exist_ok=True)
    cpp = cpp_rows(os.path.join(data, 'README.md'))
    print(code_under_test())
    head = ('| data set | seed | filter seed | params | updates | ms/update (CPU) | max RSS MB | precision | '
            'recall (known) | ATE RMS / max m | odometry ATE m | C++: updates, ms, MB, P, R, '
            'ATE | precision at the reference poses |')
    print(head)
    print('|' + '---|' * 13)
    results = []
    ceiling = {}
    for seed in a.seeds:
        for name in a.datasets:
            if (name == TURTLEBOT or a.odometry != 'noisy') and seed != a.seeds[0]:
                continue                     # one bag: no odometry seed
            for pname, fseed in [(p, f) for p in a.params for f in a.filter_seeds]:
                if name == TURTLEBOT:
                    bag, poses = os.path.join(data, 'test_turtlebot.bag'), None
                else:
                    bag, poses = convert(data, a.work, name, seed, a.odometry, a.noise)
                stem = ('%s_s%d' % (name, seed) if name == TURTLEBOT
                        else os.path.splitext(os.path.basename(bag))[0])
                runs = [('ours', os.path.join(a.work, '%s_%s_f%d' % (stem, pname, fseed)))
                        ] if a.ours == 'yes' else []
                if a.gmapping_ref:
                    runs.append(('C++', os.path.join(a.work, '%s_%s_f%d_cpp'
                                                     % (stem, pname, fseed))))
                for who, prefix in runs:
                    if who == 'ours':
                        r = run_replay(bag, PARAMS[pname], prefix, a.max_scans, fseed,
                                       a.close_loops == 'yes')
                    else:
                        r = run_reference(a.gmapping_ref, scans_dump(bag, a.work), PARAMS[pname],
                                          prefix, fseed,
                                          a.gmapping_ref_args.format(seed=fseed).split())
                    label = pname if who == 'ours' else pname + ' (C++ here)'
                    if not r['ok']:
                        print('| %s | %d | %d | %s | failed: %s |' % (name, seed, fseed, label,
                                                                      r['line']), flush=True)
                        continue
                    outputs = [(label, prefix)]
                    if who == 'ours' and a.close_loops == 'yes':
                        outputs = [(label, prefix + '_raw'),
                                   (label + ' + loop closure', prefix)]
                    for row, out in outputs:
                        sc = score(bag, poses, out) if poses else {}
                        ate, oate = sc.get('ate', {}), sc.get('odom_ate', {})
                        c = (cpp.get((name, CPP_ROW[pname])) if seed == 0 and fseed == 0
                             and who == 'ours' and a.odometry == 'noisy' and a.noise is None else None)
                        cs = ('%s, %s, %s, %s, %s, %s' % (c['updates'], c['ms'], c['rss'],
                                                          c['precision'], c['recall'], c['ate'])
                              ) if c else ''
                        key = (name, seed, pname)
                        if poses and a.ceiling == 'yes' and key not in ceiling:
                            ceiling[key] = reference_precision(
                                bag, poses, scans_dump(bag, a.work), PARAMS[pname],
                                out + '_trajectory.csv',
                                os.path.join(a.work, '%s_s%d_%s_ref' % key))
                        ms = '%d' % r['ms']
                        if row.endswith(' + loop closure') and 'lc_ms' in r:
                            ms += ' + %.0f' % r['lc_ms']     # the filter's, then the back end's
                        print('| %s | %d | %d | %s | %d | %s | %d | %s | %s | %s | %s | %s | %s |' % (
                            name, seed, fseed, row, r['updates'], ms, r['rss'],
                            sc.get('precision', '-'), sc.get('recall_known', '-'),
                            ('%.3f / %.2f' % (ate['rms_m'], ate['max_m'])) if ate else '-',
                            ('%.2f' % oate['rms_m']) if oate else '-', cs,
                            ('%.4f' % ceiling[key]) if key in ceiling else '-'), flush=True)
                        # the spread table pairs each of our rows with C++'s on the same input
                        rows = ([row] if who == 'ours' else
                                [pname] + ([pname + ' + loop closure'] if a.close_loops == 'yes' else []))
                        for variant in rows if ate else []:
                            results.append(((name, seed, variant), who, ate['rms_m'],
                                            sc.get('precision')))
                        if a.jsonl:
                            with open(a.jsonl, 'a') as f:
                                f.write(json.dumps({'data': name, 'seed': seed,
                                                    'filter_seed': fseed, 'params': pname,
                                                    'noise': a.noise,
                                                    'who': who, 'row': row, 'replay': r,
                                                    'score': sc, 'cpp': c}) + '\n')
    if len(a.filter_seeds) > 1:
        print('\n' + spread_table(results))
    if 'mission' in a.params:
        print('\n' + MISSION_NOTE)

if __name__ == '__main__':
    main()
