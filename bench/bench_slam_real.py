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
DATA = os.environ.get('SLAM_DATA', os.path.join(ROOT, '..', '..', 'shared', 'data', 'slam'))
TOOLS = os.environ.get('SLAM_TOOLS', os.path.join(ROOT, '..', '..', 'shared', 'tools'))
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


def convert(data: str, work: str, name: str, seed: int):
    """(bag, poses CSV) of a CARMEN log converted with ``seed``, cached in ``work``."""
    bag = os.path.join(work, '%s_s%d.bag' % (name, seed))
    poses = os.path.join(work, '%s_s%d_poses.csv' % (name, seed))
    if not (os.path.exists(bag) and os.path.exists(poses)):
        subprocess.run([PY, os.path.join(TOOLS, 'carmen_to_bag.py'),
                        os.path.join(data, '%s-corrected.log.gz' % name), bag,
                        '--poses', poses, '--seed', str(seed)], check=True,
                       stdout=subprocess.DEVNULL)
    return bag, poses


def run_replay(bag: str, params, prefix: str, max_scans: int, filter_seed: int = 0) -> dict:
    """Runs slam_gmapping_replay in a child process; its summary and max RSS (MB)."""
    cmd = [PY, os.path.join(ROOT, 'nodes', 'slam_gmapping_replay'), '--bag_filename', bag,
           '--scan_topic', '/scan', '--seed', str(filter_seed), '--map_file', prefix,
           '--trajectory_file', prefix + '_trajectory.csv', '--no_master',
           '--max_scans', str(max_scans)]
    if params:
        cmd += ['--params', params]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    out, _ = proc.communicate()
    line = [s for s in out.splitlines() if 'integrated' in s]
    r = {'ok': proc.returncode == 0 and bool(line), 'line': line[-1] if line else out[-300:]}
    if r['ok']:
        m = re.search(r'\((\d+) updates\).*filter (\d+) ms CPU per update.*max RSS (\d+) MB',
                      r['line'])
        r.update(updates=int(m.group(1)), ms=int(m.group(2)), rss=int(m.group(3)))
    return r


def score(bag: str, poses: str, prefix: str) -> dict:
    """slam_score.py's figures for a map and trajectory."""
    out = subprocess.run([PY, os.path.join(TOOLS, 'slam_score.py'), '--bag', bag, '--poses',
                          poses, '--map', prefix + '.yaml', '--trajectory',
                          prefix + '_trajectory.csv'], capture_output=True, text=True).stdout
    try:
        return json.loads(out[out.index('{'):])
    except ValueError:
        return {}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--datasets', nargs='+', default=CARMEN + [TURTLEBOT])
    ap.add_argument('--seeds', nargs='+', type=int, default=[0, 1, 2])
    ap.add_argument('--params', nargs='+', default=list(PARAMS), choices=list(PARAMS))
    ap.add_argument('--filter_seeds', nargs='+', type=int, default=[0],
                    help="the filter's random seeds (replay --seed); C++'s rows are seed 0")
    ap.add_argument('--max_scans', type=int, default=0, help='first N scans only (0: all)')
    ap.add_argument('--work', default='/tmp/bench_slam_real')
    ap.add_argument('--jsonl', default=None, help='append each row as JSON here')
    a = ap.parse_args()
    data = find_data()
    os.makedirs(a.work, exist_ok=True)
    cpp = cpp_rows(os.path.join(data, 'README.md'))
    head = ('| data set | seed | filter seed | params | updates | ms/update (CPU) | max RSS MB | precision | '
            'recall (known) | ATE RMS / max m | odometry ATE m | C++: updates, ms, MB, P, R, '
            'ATE |')
    print(head)
    print('|' + '---|' * 12)
    for seed in a.seeds:
        for name in a.datasets:
            if name == TURTLEBOT and seed != a.seeds[0]:
                continue                     # as shipped: one bag, no odometry seed
            for pname, fseed in [(p, f) for p in a.params for f in a.filter_seeds]:
                if name == TURTLEBOT:
                    bag, poses = os.path.join(data, 'test_turtlebot.bag'), None
                else:
                    bag, poses = convert(data, a.work, name, seed)
                prefix = os.path.join(a.work, '%s_s%d_%s_f%d' % (name, seed, pname, fseed))
                r = run_replay(bag, PARAMS[pname], prefix, a.max_scans, fseed)
                if not r['ok']:
                    print('| %s | %d | %d | %s | failed: %s |' % (name, seed, fseed, pname, r['line']),
                          flush=True)
                    continue
                sc = score(bag, poses, prefix) if poses else {}
                ate, oate = sc.get('ate', {}), sc.get('odom_ate', {})
                c = cpp.get((name, CPP_ROW[pname])) if seed == 0 and fseed == 0 else None
                cs = ('%s, %s, %s, %s, %s, %s' % (c['updates'], c['ms'], c['rss'], c['precision'],
                                                  c['recall'], c['ate'])) if c else ''
                print('| %s | %d | %d | %s | %d | %d | %d | %s | %s | %s | %s | %s |' % (
                    name, seed, fseed, pname, r['updates'], r['ms'], r['rss'],
                    sc.get('precision', '-'), sc.get('recall_known', '-'),
                    ('%.3f / %.2f' % (ate['rms_m'], ate['max_m'])) if ate else '-',
                    ('%.2f' % oate['rms_m']) if oate else '-', cs), flush=True)
                if a.jsonl:
                    with open(a.jsonl, 'a') as f:
                        f.write(json.dumps({'data': name, 'seed': seed, 'filter_seed': fseed,
                                            'params': pname,
                                            'replay': r, 'score': sc, 'cpp': c}) + '\n')
    if 'mission' in a.params:
        print('\n' + MISSION_NOTE)

if __name__ == '__main__':
    main()
