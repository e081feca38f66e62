#!/usr/bin/env python3
"""The mission's real-time factor, quiet and beside a CPU hog, for both profiles.

Each case starts its own roscore (a free port), optionally ``--hog`` busy processes,
and ``mission.launch`` (default mission, seed 0, lockstep on, real_time_factor 0),
then measures over ``--sim`` s of sim time (after ``--warmup`` s): the real-time
factor (sim s / wall s) and the CPU the whole launch used (user + sys of every
process under roslaunch, s per sim s, read from /proc). Prints one table.

    bench/bench_rtf.py                       # fast and report, 0 and 2 hog processes
    bench/bench_rtf.py --profiles fast --hogs 0 --sim 60
"""
import argparse
import os
import signal
import socket
import subprocess
import sys
import time

TICK = os.sysconf('SC_CLK_TCK')


def free_port():
    with socket.socket() as s:
        s.bind(('localhost', 0))
        return s.getsockname()[1]


def tree_cpu(root_pid):
    """user + sys CPU seconds of ``root_pid`` and all its descendants (from /proc)."""
    parent, cpu = {}, {}
    for d in os.listdir('/proc'):
        if not d.isdigit():
            continue
        try:
            with open('/proc/%s/stat' % d) as f:
                st = f.read()
        except OSError:
            continue
        fields = st[st.rindex(')') + 2:].split()
        parent[int(d)] = int(fields[1])
        cpu[int(d)] = (int(fields[11]) + int(fields[12])) / TICK
    total, todo = 0.0, [root_pid]
    while todo:
        p = todo.pop()
        total += cpu.get(p, 0.0)
        todo.extend(c for c, pp in parent.items() if pp == p)
    return total


def wait_sim(target, timeout):
    """Blocks until /clock reaches ``target`` s (this process's master); wall time then."""
    import rospy
    from rosgraph_msgs.msg import Clock
    if not rospy.core.is_initialized():
        rospy.init_node('bench_rtf_probe', anonymous=True, disable_signals=True)
    state = {'t': 0.0}
    sub = rospy.Subscriber('/clock', Clock, lambda m: state.update(t=m.clock.to_sec()))
    end = time.monotonic() + timeout
    while state['t'] < target and time.monotonic() < end:
        time.sleep(0.05)
    sub.unregister()
    return state['t']


def one_case(profile, hogs, warmup, sim_s, timeout, extra=()):
    """Runs one case; returns (rtf, cpu s per sim s, sim s measured)."""
    port = free_port()
    env = dict(os.environ, ROS_MASTER_URI='http://localhost:%d' % port)
    os.environ['ROS_MASTER_URI'] = env['ROS_MASTER_URI']
    core = subprocess.Popen(['roscore', '-p', str(port)], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    hog = [subprocess.Popen([sys.executable, '-c', 'while True: pass']) for _ in range(hogs)]
    launch = None
    try:
        launch = subprocess.Popen(['roslaunch', '--wait', 'progetto_esame', 'mission.launch',
                                   'profile:=%s' % profile, 'real_time_factor:=0',
                                   'planner_required:=false'] + list(extra), env=env,
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        t0 = wait_sim(warmup, timeout)
        w0, c0 = time.monotonic(), tree_cpu(launch.pid)
        t1 = wait_sim(t0 + sim_s, timeout)
        w1, c1 = time.monotonic(), tree_cpu(launch.pid)
        return (t1 - t0) / (w1 - w0), (c1 - c0) / max(t1 - t0, 1e-9), t1 - t0
    finally:
        for p in (launch, core):
            if p is not None and p.poll() is None:
                p.send_signal(signal.SIGINT)
                try:
                    p.wait(30)
                except subprocess.TimeoutExpired:
                    p.kill()
        for h in hog:
            h.kill()
            h.wait()


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--profiles', nargs='+', default=['fast', 'report'])
    ap.add_argument('--hogs', nargs='+', type=int, default=[0, 2])
    ap.add_argument('--warmup', type=float, default=5.0, help='sim s before measuring')
    ap.add_argument('--sim', type=float, default=40.0, help='sim s measured')
    ap.add_argument('--timeout', type=float, default=600.0, help='wall s per wait')
    ap.add_argument('--args', nargs='*', default=[],
                    help='more mission.launch args, e.g. command_latency:=0.01')
    ap.add_argument('--one', nargs=2, metavar=('PROFILE', 'HOGS'), help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.one:
        rtf, cpu, sim = one_case(a.one[0], int(a.one[1]), a.warmup, a.sim, a.timeout, a.args)
        print('RESULT %.4f %.4f %.2f' % (rtf, cpu, sim), flush=True)
        return
    with open('/proc/loadavg') as f:
        load = f.read().split()[0]
    print('mission real-time factor (seed 0, lockstep, real_time_factor 0%s), %.0f s of sim '
          'time after %.0f s; load average at the start %s on %d cores'
          % (''.join(', ' + x for x in a.args), a.sim, a.warmup, load, os.cpu_count()))
    print('%-8s %5s %8s %18s' % ('profile', 'hogs', 'RTF', 'CPU s per sim s'))
    for profile in a.profiles:
        for hogs in a.hogs:
            out = subprocess.run([sys.executable, __file__, '--one', profile, str(hogs),
                                  '--warmup', str(a.warmup), '--sim', str(a.sim),
                                  '--timeout', str(a.timeout), '--args'] + a.args,
                                 stdout=subprocess.PIPE, text=True)
            line = [x for x in out.stdout.splitlines() if x.startswith('RESULT')]
            if not line:
                print('%-8s %5d %8s %18s' % (profile, hogs, 'failed', ''), flush=True)
                continue
            rtf, cpu, _ = (float(v) for v in line[0].split()[1:])
            print('%-8s %5d %8.2f %18.2f' % (profile, hogs, rtf, cpu), flush=True)


if __name__ == '__main__':
    main()
