"""slam_gmapping_replay: the filter run offline over a bag, as C++'s slam_gmapping_replay.

``rosrun progetto_esame slam_gmapping_replay --bag_filename B --scan_topic /scan
[--seed N] [--map_file PREFIX] [--trajectory_file PATH] [--params YAML]
[--close_loops [--loop_layout estimate|fused] [--no_odometry_from_loops]
[--odometry_calibration filter|loops|solution] [--loop_noise walk|scale|ml]
[--no_check_calibration] [--no_rematch] [--[no_]rematch_odometry]
[--no_filter_from_loops] [--no_scale_from_crispness] [--filter_xy_floor F]
[--raw_map_file PREFIX]]``

Every scan of ``--scan_topic`` is fed to the filter with the odometry pose
``odom_frame -> base_frame`` that the bag's /tf (and /tf_static) give at its stamp;
no scan is dropped. Parameters: ``/slam_gmapping/*`` on a running master when there
is one (as the C++ tool reads them), else the ``--params`` YAML file, else
gmapping's defaults. Frame ids with a leading slash (tf1 style) are accepted. At the
end it writes the best particle's map in map_server format (``PREFIX.yaml`` +
``PREFIX.pgm``) and its whole trajectory, ``stamp,x,y,theta`` one row per integrated
scan, and prints one summary line (updates, CPU ms per update, max RSS).

``--close_loops`` (not in C++'s tool) runs the offline loop closure of
:mod:`progetto_esame.slam.posegraph` over the best particle's trajectory and writes
the map drawn at the corrected poses and the corrected trajectory instead (the
graph: the filter's increments, the bag's odometry with its error measured against
the filter's trajectory, and the loops its scans close);
``--raw_map_file PREFIX`` keeps the filter's own map and trajectory
(``PREFIX.yaml``, ``PREFIX_trajectory.csv``) beside them. ``--loop_layout fused``
lays out the scans each loop match compares by the filter and the odometry together
(``LoopClosureParams.layout``; on the shared logs better with the report's set,
level to worse with gmapping's defaults). The odometry's heading is re-weighed by
how well it agrees with the accepted loop edges (``LoopClosureParams.
odometry_from_loops``, docs/slam.md, session 13); ``--no_odometry_from_loops``
weighs it as measured against the filter alone (session 12's graph). Before that,
``--odometry_calibration loops|solution`` fits the odometry's systematic errors again
by the loop edges or against the last loop-closed solution instead of the filter
(``LoopClosureParams.odometry_calibration``, docs/slam.md, session 14).
The factor comes from the likelihood of the loop edges with the odometry's walk they
share, so that the edges of one revisit are one witness (``LoopClosureParams.
loop_noise`` walk, docs/slam.md, session 29); ``--loop_noise scale`` takes it from
their median chi^2 instead, each edge a witness (before session 29), and ``--loop_noise
ml`` re-weighs the odometry's heading noise per metre and per radian apart (session 15).
The odometry's calibration to the filter is kept only where the loop edges find its
headings likelier than the logged ones (a lost filter bends it);
``--no_check_calibration`` keeps it always (``LoopClosureParams.check_calibration``,
docs/slam.md, session 16).
After the first round the kept loop edges are matched again on the last solution's
layout of their scans instead of the filter's, whose heading jitter bends them, and
the match that scores higher is kept (``LoopClosureParams.rematch``, docs/slam.md,
sessions 17-19); ``--no_rematch`` keeps every edge as first matched.
``--rematch_odometry`` matches them on the odometry's layout of their scans too
(``LoopClosureParams.rematch_odometry``, docs/slam.md, session 19).
Once the loops re-weigh the odometry, the filter's steps are weighed by the heading
walk the loops leave to them (``LoopClosureParams.filter_from_loops``, docs/slam.md,
session 20); ``--no_filter_from_loops`` holds them to ``sigma_seq_theta``.
Where the laser sees beyond maxUrange, the solution is then scaled to where the end
points of its beams to 30 m fall crispest (``LoopClosureParams.scale_from_crispness``,
docs/slam.md, session 21: loops hardly see the scale, a filter matching to 6 m biased
it by 0.4-0.7 %); ``--no_scale_from_crispness`` keeps the solution's scale.
The filter's step into a pose where no particle's match scored above minimumScore
(the pose is the motion model's draw, its heading the sampled noise) is left out and
the odometry carries the graph there (``LoopClosureParams.drop_unmatched``,
docs/slam.md, session 24); ``--no_drop_unmatched`` keeps every step.
The odometry's translation stds, measured against the filter as its heading stds are,
are scaled by the loops' factor for the heading's
(``LoopClosureParams.translation_from_loops``, docs/slam.md, session 25);
``--no_translation_from_loops`` keeps them as measured.
The filter's steps weigh in x and y as their scans' walls constrain a match: along a
corridor's axis, where a scan match keeps only the motion model's guess, down to
``--filter_xy_floor`` of the best direction's information (``LoopClosureParams.
filter_xy_floor`` 0.2, docs/slam.md, session 30); ``--filter_xy_floor 1`` weighs them
the same in every direction.
"""
import argparse
import math
import os
import resource
import sys
import time
from typing import Any, Callable, Dict, Optional

import numpy as np

from progetto_esame.common.geometry import yaw_from_quaternion
from progetto_esame.common.map_io import MapData, save_map
from progetto_esame.common.params import MISSING, ParamError, fill_params
from progetto_esame.slam import GridSlamProcessor, LaserGeometry
from progetto_esame.slam.node_params import SlamNodeParams, strip_slash
from progetto_esame.slam.posegraph import LoopClosureParams

NODE = '/slam_gmapping'


def _master_lookup() -> Optional[Callable[[str], Any]]:
    """A lookup of /slam_gmapping/NAME on a running master, None without a master."""
    try:
        import rosgraph
        import rospy
        if not rosgraph.is_master_online():
            return None
        names = set(rospy.get_param_names())
    except Exception:                       # no master, no ROS environment
        return None

    def lookup(name: str) -> Any:
        key = NODE + '/' + name
        return rospy.get_param(key) if key in names else MISSING
    return lookup


def _dict_lookup(values: Dict[str, Any]) -> Callable[[str], Any]:
    return lambda name: values.get(name, MISSING)


def load_params(params_file: Optional[str] = None, use_master: bool = True):
    """(SlamNodeParams, where they came from): master, YAML file or gmapping's defaults."""
    lookup, source = None, 'defaults'
    if use_master:
        lookup = _master_lookup()
        if lookup is not None:
            source = 'master %s/*' % NODE
    if lookup is None and params_file:
        import yaml
        with open(params_file) as f:
            values = yaml.safe_load(f) or {}
        lookup, source = _dict_lookup(values), params_file
    if lookup is None:
        lookup = _dict_lookup({})
    return fill_params(SlamNodeParams, lookup), source


def _rotation(q) -> np.ndarray:
    x, y, z, w = q.x, q.y, q.z, q.w
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def _tf_buffer(bag, frames: SlamNodeParams):
    """A tf2 buffer holding every transform of the bag (slashes stripped), except a
    map -> odom another node recorded (returned as its count)."""
    import rospy
    import tf2_py
    start, end = bag.get_start_time(), bag.get_end_time()
    buf = tf2_py.BufferCore(rospy.Duration(max(10.0, end - start + 10.0)))
    foreign = 0
    from geometry_msgs.msg import TransformStamped
    for topic, msg, _ in bag.read_messages(topics=['/tf', '/tf_static']):
        for rec in msg.transforms:
            t = TransformStamped()          # the bag's own class: tf2 wants geometry_msgs'
            t.header.stamp = rec.header.stamp
            t.header.frame_id = strip_slash(rec.header.frame_id)
            t.child_frame_id = strip_slash(rec.child_frame_id)
            tr, q = rec.transform.translation, rec.transform.rotation
            t.transform.translation.x, t.transform.translation.y = tr.x, tr.y
            t.transform.translation.z = tr.z
            t.transform.rotation.x, t.transform.rotation.y = q.x, q.y
            t.transform.rotation.z, t.transform.rotation.w = q.z, q.w
            if t.child_frame_id == frames.odom_frame and t.header.frame_id == frames.map_frame:
                foreign += 1
                continue
            if topic == '/tf_static':
                buf.set_transform_static(t, 'bag')
            else:
                buf.set_transform(t, 'bag')
    return buf, foreign


def bag_scans(bag, frames: SlamNodeParams, scan_topic: str, out: Dict[str, Any],
              log: Callable[[str], None] = print):
    """Every scan of ``scan_topic`` in an open bag with what the filter needs: yields
    (message, odometry pose (x, y, theta) of ``base_frame`` at its stamp, the laser's
    (translation, rotation) in ``base_frame`` for the first scan yielded, else None).
    Scans without an odometry transform are counted in ``out['no_tf']`` and skipped."""
    buf, foreign = _tf_buffer(bag, frames)
    if foreign:
        log('slam_gmapping_replay: the bag holds %d transforms %s -> %s from another '
            'node; ignored (this replay computes its own)'
            % (foreign, frames.map_frame, frames.odom_frame))
    first = True
    for _, msg, _ in bag.read_messages(topics=[scan_topic]):
        out['scans'] = out.get('scans', 0) + 1
        frame = strip_slash(msg.header.frame_id)
        try:
            t = buf.lookup_transform_core(frames.odom_frame, frames.base_frame,
                                          msg.header.stamp)
            lt = (buf.lookup_transform_core(frames.base_frame, frame, msg.header.stamp)
                  if first else None)
        except Exception as e:               # tf2 raises its own exception types
            out['no_tf'] = out.get('no_tf', 0) + 1
            if out['no_tf'] <= 3:
                log('slam_gmapping_replay: scan %d at %.3f skipped: %s'
                    % (out['scans'], msg.header.stamp.to_sec(), e))
            continue
        laser = None
        if first:
            laser = (lt.transform.translation, _rotation(lt.transform.rotation))
            first = False
        tr = t.transform.translation
        yield msg, (tr.x, tr.y, yaw_from_quaternion(t.transform.rotation)), laser


def replay(bag_filename: str, scan_topic: str, params: SlamNodeParams,
           seed: Optional[int] = None, max_scans: int = 0,
           log: Callable[[str], None] = print) -> Dict[str, Any]:
    """Feeds every scan of the bag to a GridSlamProcessor; returns the processor and
    counts (scans, integrated, skipped for a missing transform, CPU s of the filter)."""
    import rosbag
    slam = GridSlamProcessor(params, seed=seed)
    out = {'slam': slam, 'scans': 0, 'integrated': 0, 'no_tf': 0, 'refused': 0,
           'filter_cpu_s': 0.0, 'odometry': []}
    with rosbag.Bag(bag_filename) as bag:
        n = None
        for msg, odom, laser in bag_scans(bag, params, scan_topic, out, log):
            if laser is not None:
                tr, rot = laser
                n = len(msg.ranges)
                angles = msg.angle_min + msg.angle_increment * np.arange(n)
                slam.configure_laser(LaserGeometry(angles, (tr.x, tr.y), rot[:2, :2]),
                                     max(0.0, float(msg.range_min)), float(msg.range_max))
            if len(msg.ranges) != n:
                out['refused'] += 1
                continue
            c0 = time.process_time()
            if slam.process_scan(np.asarray(msg.ranges, dtype=float), odom,
                                 msg.header.stamp.to_sec()):
                out['integrated'] += 1
                out['odometry'].append(odom)
            out['filter_cpu_s'] += time.process_time() - c0
            if max_scans and out['scans'] >= max_scans:
                break
    return out


def write_trajectory(path: str, traj: np.ndarray) -> None:
    """``stamp,x,y,theta`` CSV, one row per integrated scan (s, m, m, rad)."""
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    with open(path, 'w') as f:
        f.write('stamp,x,y,theta\n')
        for row in traj:
            f.write('%.6f,%.6f,%.6f,%.6f\n' % tuple(row))


def _write_map(prefix: str, m) -> None:
    folder, name = os.path.split(os.path.abspath(prefix))
    save_map(folder, name, MapData(m.data, m.resolution, (m.origin[0], m.origin[1], 0.0)))


def close_trajectory_loops(slam: GridSlamProcessor, traj: np.ndarray,
                           odometry: Optional[np.ndarray] = None, lp=None,
                           matched: Optional[np.ndarray] = None):
    """(trajectory, map, stats) after offline loop closure of the filter's best
    trajectory ``traj`` (rows stamp, x, y, theta), with the odometry poses at the same
    scans as edges whose stds are measured against the filter's trajectory
    (``posegraph.odometry_noise``: srr..stt are the filter's sampling noise, inflated
    on purpose, not the odometry's): the map is drawn at the corrected poses from the
    scans the filter integrated, as slam_gmapping's updateMap. ``matched`` (N,) bools
    (``GridSlamProcessor.matched_steps``): which of the filter's poses are its scan
    matches', for ``LoopClosureParams.drop_unmatched``."""
    from progetto_esame.slam.posegraph import close_loops, scan_points
    from progetto_esame.slam.processor import map_from_trajectory
    c0 = time.process_time()
    points = [scan_points(r, slam.geometry, slam.range_min, slam.range_max, slam.max_urange)
              for r in slam.history_ranges]
    use_odom = odometry is not None and len(odometry) == len(traj)
    poses, st = close_loops(traj[:, 1:], points, lp, odometry=odometry if use_odom else None,
                            matched=matched)
    poses = rescale_by_crispness(slam, poses, lp or LoopClosureParams(), st)
    m = map_from_trajectory(slam.params, slam.geometry, slam.range_min, slam.range_max,
                            poses, slam.history_ranges)
    st['cpu_s'] = time.process_time() - c0
    out = traj.copy()
    out[:, 1:] = poses
    return out, m, st


def rescale_by_crispness(slam: GridSlamProcessor, poses: np.ndarray, lp: LoopClosureParams,
                         stats: dict) -> np.ndarray:
    """``poses`` at the scale where the end points of the integrated scans' beams to
    ``lp.crisp_range`` fall crispest (``crispness.crisp_scale``; ``stats['crisp_scale']``),
    when ``lp.scale_from_crispness`` and the laser sees ``lp.crisp_beyond`` beyond the
    filter's maxUrange: those beams are what the filter's steps did not see (otherwise
    ``poses`` as given)."""
    from progetto_esame.slam.crispness import crisp_scale, scale_trajectory
    from progetto_esame.slam.posegraph import scan_points
    reach = min(lp.crisp_range, slam.range_max)
    if not lp.scale_from_crispness or reach < slam.max_urange + lp.crisp_beyond or len(poses) < 2:
        return poses
    points = [scan_points(r, slam.geometry, slam.range_min, slam.range_max, reach)
              for r in slam.history_ranges]
    scale, _ = crisp_scale(poses, points, slam.params.delta)
    stats['crisp_scale'] = scale
    return scale_trajectory(poses, scale)


def loop_closure_params(a: argparse.Namespace) -> LoopClosureParams:
    """The back end's parameters as the command line ``a`` sets them."""
    return LoopClosureParams(layout=a.loop_layout,
                             odometry_from_loops=not a.no_odometry_from_loops,
                             odometry_calibration=a.odometry_calibration,
                             loop_noise=a.loop_noise,
                             check_calibration=not a.no_check_calibration,
                             rematch=a.rematch, rematch_odometry=a.rematch_odometry,
                             filter_from_loops=a.filter_from_loops,
                             scale_from_crispness=a.scale_from_crispness,
                             drop_unmatched=a.drop_unmatched,
                             translation_from_loops=a.translation_from_loops,
                             filter_xy_floor=a.filter_xy_floor,
                             weak_view_score=(None if a.no_weak_loops
                                              else LoopClosureParams.weak_view_score),
                             window_sigmas=(0.0 if a.fixed_loop_window
                                            else LoopClosureParams.window_sigmas))


def parser() -> argparse.ArgumentParser:
    """The command line (see the module docstring)."""
    ap = argparse.ArgumentParser(prog='slam_gmapping_replay', description=__doc__.split('\n')[0])
    ap.add_argument('--bag_filename', required=True)
    ap.add_argument('--scan_topic', default='/scan')
    ap.add_argument('--seed', type=int, default=None, help='random seed (default: random)')
    ap.add_argument('--map_file', default='map', help='output prefix (PREFIX.yaml + .pgm)')
    ap.add_argument('--trajectory_file', default='trajectory.csv')
    ap.add_argument('--params', default=None,
                    help='YAML of slam_gmapping parameters, used when no master is running')
    ap.add_argument('--no_master', action='store_true', help='do not read parameters from a master')
    ap.add_argument('--max_scans', type=int, default=0, help='stop after N scans (0: all)')
    ap.add_argument('--close_loops', action='store_true',
                    help='correct the trajectory by offline loop closure (a pose graph)')
    ap.add_argument('--loop_layout', choices=('estimate', 'fused'), default='estimate',
                    help="with --close_loops: lay out the scans a loop match compares by the "
                         "filter's poses (estimate) or by the filter and the odometry together "
                         "(fused; docs/slam.md, session 12)")
    ap.add_argument('--no_odometry_from_loops', action='store_true',
                    help="with --close_loops: do not scale the odometry's heading error by "
                         "its agreement with the loop edges (docs/slam.md, session 13)")
    ap.add_argument('--odometry_calibration', choices=('filter', 'loops', 'solution'),
                    default=LoopClosureParams.odometry_calibration,
                    help="with --close_loops: fit the odometry's scale, turn gain and drift to "
                         "the filter (filter), correct its turn gain and drift by the loop edges "
                         "(loops) or fit them again to the last loop-closed solution (solution; "
                         "docs/slam.md, session 14)")
    ap.add_argument('--filter_xy_floor', type=float, default=LoopClosureParams.filter_xy_floor,
                    help="with --close_loops: the least share of the filter's xy information in "
                         "a direction its scan's walls do not constrain (a corridor's axis), "
                         "1 for the same in every direction (docs/slam.md, session 30)")
    ap.add_argument('--loop_noise', choices=('walk', 'scale', 'ml'),
                    default=LoopClosureParams.loop_noise,
                    help="with --close_loops: re-weigh the odometry's heading noise by the loop "
                         "edges with one factor by their likelihood, the edges of one revisit "
                         "one witness (walk; docs/slam.md, session 29), one factor by their "
                         "median chi^2 (scale) or a factor per metre and per radian by their "
                         "likelihood (ml; session 15)")
    ap.add_argument('--no_check_calibration', action='store_true',
                    help="with --close_loops: keep the odometry's calibration to the filter even "
                         "where the loop edges prefer its headings as logged (docs/slam.md, "
                         "session 16)")
    ap.add_argument('--no_rematch', dest='rematch', action='store_false',
                    help="with --close_loops: keep every loop edge as first matched, on the "
                         "filter's layout of its scans, instead of matching it again on the "
                         "last solution's (docs/slam.md, sessions 17-19)")
    ap.add_argument('--rematch', dest='rematch', action='store_true',
                    help="with --close_loops: match the loop edges again on the last solution "
                         "(the default since session 19; kept for older command lines)")
    ap.add_argument('--rematch_odometry', dest='rematch_odometry', action='store_true',
                    default=LoopClosureParams.rematch_odometry,
                    help="with --close_loops: match the loop edges again on the odometry's "
                         "layout of their scans too, keeping the match that scores highest "
                         "(docs/slam.md, session 19)")
    ap.add_argument('--no_rematch_odometry', dest='rematch_odometry', action='store_false',
                    help="with --close_loops: not on the odometry's layout")
    ap.add_argument('--no_scale_from_crispness', dest='scale_from_crispness',
                    action='store_false', default=LoopClosureParams.scale_from_crispness,
                    help="with --close_loops: keep the solution's scale (by default, where the "
                         'laser sees beyond maxUrange, the scale at which the end points of its '
                         'beams to %g m fall crispest)' % LoopClosureParams.crisp_range)
    ap.add_argument('--no_filter_from_loops', dest='filter_from_loops', action='store_false',
                    default=LoopClosureParams.filter_from_loops,
                    help="with --close_loops: weigh the filter's steps by sigma_seq_theta alone "
                         "instead of by the heading walk the loop edges leave to it "
                         "(docs/slam.md, session 20)")
    ap.add_argument('--no_drop_unmatched', dest='drop_unmatched', action='store_false',
                    default=LoopClosureParams.drop_unmatched,
                    help="with --close_loops: keep the filter's steps into poses whose match "
                         'scored at most minimumScore (by default left out: the pose is the '
                         "motion model's draw; docs/slam.md, session 24)")
    ap.add_argument('--no_translation_from_loops', dest='translation_from_loops',
                    action='store_false', default=LoopClosureParams.translation_from_loops,
                    help="with --close_loops: keep the odometry's translation stds as measured "
                         "against the filter (by default scaled by the loops' factor for its "
                         'heading stds; docs/slam.md, session 25)')
    ap.add_argument('--no_weak_loops', action='store_true',
                    help="with --close_loops: keep only the loop candidates that reach "
                         "min_view_score (by default those from %g up are kept too where the "
                         "last solution's marginal covariance of the pair agrees with them; "
                         'docs/slam.md, session 27)' % LoopClosureParams.weak_view_score)
    ap.add_argument('--fixed_loop_window', action='store_true',
                    help='with --close_loops: search every loop candidate over search_xy / '
                         'search_theta (by default over %g standard deviations of where the '
                         "graph puts the pair, up to max_search_xy / max_search_theta; "
                         'docs/slam.md, session 28)' % LoopClosureParams.window_sigmas)
    ap.add_argument('--raw_map_file', default=None,
                    help="with --close_loops: also write the filter's own map and trajectory")
    return ap


def main(argv=None) -> int:
    """Command line entry point (see the module docstring)."""
    import rospy
    argv = rospy.myargv(sys.argv if argv is None else argv)[1:]
    a = parser().parse_args(argv)
    try:
        params, source = load_params(a.params, use_master=not a.no_master)
    except (ParamError, OSError) as e:
        print('slam_gmapping_replay: bad parameters: %s' % e, file=sys.stderr)
        return 2
    print('slam_gmapping_replay: parameters from %s: %d particles' % (source, params.particles))
    c0 = time.process_time()
    w0 = time.time()
    r = replay(a.bag_filename, a.scan_topic, params, a.seed, a.max_scans)
    slam = r['slam']
    if slam.count == 0:
        print('slam_gmapping_replay: no scan integrated (%d read, %d without transform)'
              % (r['scans'], r['no_tf']), file=sys.stderr)
        return 1
    try:
        traj = slam.trajectory()
        matched = slam.matched_steps()
        m = slam.occupancy_grid()
        loops = ''
        if a.close_loops:
            if a.raw_map_file:
                _write_map(a.raw_map_file, m)
                write_trajectory(a.raw_map_file + '_trajectory.csv', traj)
            # the back end needs the scans and the trajectory, not the particles' maps:
            # their memory goes to it (aces with defaults: max RSS 449 -> 283 MB)
            slam.release_maps()
            traj, m, st = close_trajectory_loops(slam, traj, np.asarray(r['odometry']),
                                                 loop_closure_params(a), matched)
            loops = ('; loop closure: %d loop edges of %d matched (%d tried, %d matched '
                     "again on the solution, %d of them on the odometry's layout), %d of the "
                     "filter's steps left out (the "
                     "odometry contradicts them), odometry "
                     'error measured %.3f m/m %.3f m/rad %.4f rad/m %.3f rad/rad, the '
                     "filter's step jitter %.3f m %.4f rad, %.1f s CPU"
                     % ((st['loops'], st['accepted'], st['tried'], st['rematched'],
                         st['rematched_odometry'], st.get('sequential_gated', 0))
                        + st.get('odometry_sigma', (math.nan,) * 4)
                        + st.get('filter_sigma', (math.nan,) * 2) + (st['cpu_s'],)))
            if st.get('unmatched'):
                loops += (", %d more left out: the filter's pose there is the motion model's "
                          "draw (its match scored at most minimumScore)" % st['unmatched'])
            if 'odometry_loop_calibration' in st:
                loops += (", the odometry's turn gain corrected by %+.4f and its heading drift "
                          "by %+.5f rad/m by the loop edges" % st['odometry_loop_calibration'])
            if 'odometry_solution_calibration' in st:
                loops += (", the odometry's scale %.4f, turn gain %.4f, heading drift %+.5f "
                          "rad/m fitted to the solution" % st['odometry_solution_calibration'])
            if 'odometry_calibration_by_loops' in st:
                keep, ll_raw, ll_cal = st['odometry_calibration_by_loops']
                loops += (", the odometry's calibration to the filter %s by the loop edges "
                          "(log-likelihood %+.1f against its headings as logged)"
                          % ('kept' if keep else 'dropped', ll_cal - ll_raw))
            if 'odometry_loop_noise' in st:
                loops += (", the odometry's heading noise x %.2f per m and x %.2f per rad by the "
                          "loop edges" % st['odometry_loop_noise'])
            if 'odometry_loop_scale' in st:
                loops += (", the odometry's heading error%s x %.2f by the loop edges"
                          % (' and translation error' if a.translation_from_loops else '',
                             st['odometry_loop_scale']))
            if 'filter_theta_rms' in st:
                loops += (", the filter's steps weighed as %.2f deg RMS off in heading"
                          % math.degrees(st['filter_theta_rms']))
            if 'crisp_scale' in st:
                loops += (', the trajectory scaled by %.4f (its scans crispest there)'
                          % st['crisp_scale'])
        _write_map(a.map_file, m)
        write_trajectory(a.trajectory_file, traj)
    except OSError as e:
        print('slam_gmapping_replay: cannot write the results: %s' % e, file=sys.stderr)
        return 1
    cpu = time.process_time() - c0
    rss_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    updates = max(1, slam.count - 1)
    print('slam_gmapping_replay: %d scans, %d integrated (%d updates), %d without transform; '
          'filter %.0f ms CPU per update, whole run %.1f s CPU (%.1f s wall), max RSS %.0f MB; '
          'map %s.yaml, trajectory %s%s'
          % (r['scans'], slam.count, slam.count - 1, r['no_tf'],
             1000.0 * r['filter_cpu_s'] / updates, cpu, time.time() - w0, rss_mb,
             a.map_file, a.trajectory_file, loops))
    return 0 if math.isfinite(cpu) else 1
