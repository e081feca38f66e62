#!/usr/bin/env python3
"""Benchmark of the QR detector: detection rate by distance and viewing angle, and CPU ms
per 1280x720 frame, for the report's pipeline and each alternative.

Frames are rendered by the simulator itself (no ROS master): the report's world, the
robot placed in code so that its camera sees marker id1, id2 or id3 from a distance
(horizontal, camera to marker centre) and a viewing angle (off the marker's normal),
the marker at a few bearings in the image; only poses the robot can really take
(inside the world, touching nothing, clear line of sight) are used. Frames without
any marker in view count the false detections. Every method sees the same frames.

Times are the CPU time of the decoding thread (time.thread_time, OpenCV on one
thread), RGB array in -> symbols out, so other processes on the machine do not
inflate them. Run from a sourced workspace: /usr/bin/python3 bench/bench_qr.py
"""
import argparse
import math
import os
import sys
import time
from collections import defaultdict

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', 'src'))
from progetto_esame.common.blas import limit_blas_threads  # noqa: E402
from progetto_esame.common.world import load_world  # noqa: E402
from progetto_esame.perception.detector import DEFAULT_STAGES, QRDetector  # noqa: E402
from progetto_esame.perception.stages import (  # noqa: E402
    binarize,
    candidate_regions,
    grey_image,
    rectify,
    zbar_decode,
)
from progetto_esame.sim.markers import qr_modules  # noqa: E402
from progetto_esame.sim.simulation import SimConfig, Simulation  # noqa: E402
from progetto_esame.sim.viewing import camera_mount, markers_in_view, robot_fits, viewing_pose  # noqa: E402,E501

DISTANCES = (0.4, 0.5, 0.7, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0)
ANGLES = (0, 15, 30, 45, 60)
BEARINGS = (0.0, 0.15, -0.15, 0.3, -0.3)   # rad, marker left (+) / right (-) of the optical axis


class _OpenCVSecondStage:
    """The report's path, then OpenCV's QRCodeDetector on each region it did not decode:
    detectAndDecode when this OpenCV can decode (Debian's 4.6 is built without quirc: it
    only locates), else its located corners rectified and handed to zbar."""

    def __init__(self):
        import cv2
        self.cv2 = cv2
        self.qcd = cv2.QRCodeDetector()
        self.first = QRDetector(stages=['binary'])

    def detect(self, rgb):
        grey = grey_image(rgb)
        found = [s.data for s in self.first.detect_grey(grey)]
        if found:
            return found
        for x0, y0, x1, y1 in candidate_regions(binarize(grey)):
            crop = grey[y0:y1, x0:x1]
            text, pts, _ = self.qcd.detectAndDecode(crop)
            if text:
                found.append(text)
                continue
            if pts is None:
                continue
            warped, _ = rectify(crop, pts.reshape(4, 2))
            found.extend(d.data.decode() for d in zbar_decode(warped))
        return found


class _Pyramid:
    """The report's whole-frame path on the half-resolution level of the image pyramid
    (cv2.pyrDown): a quarter of the pixels for zbar."""

    def __init__(self):
        import cv2
        self.cv2 = cv2
        self.det = QRDetector(stages=['binary'], roi=False)

    def detect(self, rgb):
        return [s.data for s in self.det.detect_grey(self.cv2.pyrDown(grey_image(rgb)))]


def _lib(**kw):
    det = QRDetector(**kw)
    return lambda rgb: [s.data for s in det.detect(rgb)]


METHODS = [
    ('report: whole frame, threshold 50, zbar', _lib(stages=['binary'], roi=False)),
    ('pyramid: report on the half-size frame', _Pyramid().detect),
    ('raw grey into zbar, whole frame', _lib(stages=['grey'], roi=False)),
    ('ROI, binary (report on regions)', _lib(stages=['binary'])),
    ('ROI, grey', _lib(stages=['grey'])),
    ('ROI, binary + grey', _lib(stages=['binary', 'grey'])),
    ('ROI, binary + upscaled', _lib(stages=['binary', 'upscaled'])),
    ('ROI, binary + rectified', _lib(stages=['binary', 'rectified'])),
    ('ROI, binary + OpenCV QRCodeDetector', _OpenCVSecondStage().detect),
    ('ROI, binary + rectified + upscaled', _lib(stages=['binary', 'rectified', 'upscaled'])),
    ('ROI, binary + grid + rectified + upscaled',
     _lib(stages=['binary', 'grid', 'rectified', 'upscaled'])),
    ('ROI, binary + grid (the default before zxing)', _lib(stages=['binary', 'grid'])),
    ('zxing-cpp alone, whole frame', _lib(stages=['zxing'])),
    ('%s (default)' % ' + '.join(DEFAULT_STAGES), _lib(stages=list(DEFAULT_STAGES))),
]


def envelope_poses(world, samples, rng):
    """(marker id, distance, angle deg, pose) for each cell of the grid: up to ``samples``
    feasible poses spread over the markers, the two sides of the normal and the bearings."""
    out = []
    for d in DISTANCES:
        for a in ANGLES:
            options = []
            for m in world.markers:
                for sign in ((1, -1) if a else (1,)):
                    for b in BEARINGS:
                        pose = viewing_pose(m, d, sign * math.radians(a), b)
                        seen = [v for v in markers_in_view(world, pose) if v[0].id == m.id]
                        # the whole symbol inside the image, horizontally
                        half = math.atan2(m.size / 2, d)
                        if (robot_fits(world, pose[0], pose[1]) and seen
                                and abs(b) + half < 1.39 / 2):
                            options.append((m.id, pose))
            rng.shuffle(options)
            # round-robin over the markers, so each one is in the cell when possible
            by_marker = defaultdict(list)
            for mid, pose in options:
                by_marker[mid].append(pose)
            picked = []
            while len(picked) < samples and any(by_marker.values()):
                for mid in sorted(by_marker):
                    if by_marker[mid] and len(picked) < samples:
                        picked.append((mid, by_marker[mid].pop()))
            out.extend((mid, d, a, pose) for mid, pose in picked)
    return out


def empty_poses(world, n, rng):
    """``n`` random feasible poses with no marker within 8 m in the field of view."""
    out = []
    xmin, ymin, xmax, ymax = world.bounds
    while len(out) < n:
        pose = (rng.uniform(xmin, xmax), rng.uniform(ymin, ymax), rng.uniform(-math.pi, math.pi))
        if robot_fits(world, pose[0], pose[1]) and not markers_in_view(world, pose, hfov=1.6):
            out.append(pose)
    return out


def sim_part(argv=None):
    """The simulator envelope: the report's world, frames rendered by the simulator."""
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--samples', type=int, default=6, help='frames per distance x angle cell')
    ap.add_argument('--empty', type=int, default=30, help='frames without a marker')
    ap.add_argument('--renderer', default='auto', help="egl, tiny or auto")
    ap.add_argument('--seed', type=int, default=1)
    ap.add_argument('--marker-size', type=float, default=None,
                    help='side (m) of every marker instead of the world file\'s (a what-if)')
    ap.add_argument('--marker-height', type=float, default=None,
                    help='height (m) of every marker\'s centre instead of the world file\'s')
    ap.add_argument('--blas-threads', type=int, default=1,
                    help='OpenBLAS threads (1: as the opencv node runs; 0: leave as it is)')
    a = ap.parse_args(argv)
    import cv2
    cv2.setNumThreads(1)
    if a.blas_threads > 0:
        limit_blas_threads(a.blas_threads)
    rng = np.random.default_rng(a.seed)
    world = load_world()
    for m in world.markers:
        m.size = a.marker_size or m.size
        m.height = a.marker_height or m.height
    sim = Simulation(world, config=SimConfig(renderer=a.renderer))
    frames = [(mid, d, ang, pose) for mid, d, ang, pose in envelope_poses(world, a.samples, rng)]
    frames += [(None, None, None, pose) for pose in empty_poses(world, a.empty, rng)]
    ok = defaultdict(lambda: defaultdict(int))       # method -> (d, a) -> successes
    total = defaultdict(int)                         # (d, a) -> frames
    wrong = defaultdict(int)                         # method -> frames with a wrong symbol
    ms_marker = defaultdict(list)
    ms_empty = defaultdict(list)
    render = []
    t_start = time.monotonic()
    try:
        for mid, d, ang, pose in frames:
            sim.set_pose(*pose)
            sim.step(10)
            t = time.perf_counter()
            rgb = sim.camera_image()
            render.append(time.perf_counter() - t)
            if mid is not None:
                total[(d, ang)] += 1
            for name, fn in METHODS:
                costs = []
                for _ in range(2):                   # the lower of two runs
                    t = time.thread_time()
                    found = fn(rgb)
                    costs.append(time.thread_time() - t)
                (ms_marker if mid else ms_empty)[name].append(1e3 * min(costs))
                if mid is None:
                    wrong[name] += bool(found)
                else:
                    ok[name][(d, ang)] += found == [mid]
                    wrong[name] += any(s != mid for s in found)
    finally:
        sim.close()

    # cv_bridge's share in the node: sensor_msgs/Image rgb8 -> grey array
    msg_ms = float('nan')
    try:
        from cv_bridge import CvBridge
        from sensor_msgs.msg import Image

        from progetto_esame.nodes.qr_detector import grey_from_msg
        m = Image(height=720, width=1280, encoding='rgb8', step=3840, data=rgb.tobytes())
        bridge = CvBridge()
        costs = []
        for _ in range(20):
            t = time.thread_time()
            grey_from_msg(m, bridge)
            costs.append(time.thread_time() - t)
        msg_ms = 1e3 * float(np.median(costs))
    except ImportError as e:
        print('(cv_bridge not available: %s)' % e)

    n_marker = sum(total.values())
    print('# QR detector benchmark: %d frames with a marker, %d without, renderer %s, '
          '%.0f ms per rendered frame, %.0f s in all, load average %.1f'
          % (n_marker, a.empty, sim.renderer_name, 1e3 * np.median(render),
             time.monotonic() - t_start, os.getloadavg()[0]))
    print()
    m = world.markers[0]
    modules = qr_modules(m.id).shape[0]
    cam = camera_mount()
    CAMERA_HFOV, CAMERA_PITCH, CAMERA_Z = cam.hfov, cam.pitch, cam.z
    fx = 640.0 / math.tan(CAMERA_HFOV / 2)
    tan_v = math.tan(CAMERA_HFOV / 2) * 720 / 1280.0
    per_module = fx * m.size / modules            # pixels per module at 1 m, head-on
    top = m.height + m.size / 2 - CAMERA_Z                  # marker top above the camera
    near = top / math.tan(CAMERA_PITCH + math.atan(tan_v))
    print('Markers: %.2f m, centre %.2f m high (%d modules with the border). Distance: '
          'horizontal, camera to marker centre. Angle: off the marker\'s normal. Physical '
          'limits: below %.2f m the top of the marker (%.2f m high) is above the camera\'s '
          'view (%.3f m high, pitched up %.2f rad, vertical half-FOV %.1f deg); a module '
          'spans %.2f cos(angle) / distance pixels (fx = %.0f px): 1.5 px at %.1f m head-on '
          'and %.1f m at 45 deg, 1 px at %.1f m and %.1f m. The default stages: %s.'
          % (m.size, m.height, modules, near, m.height + m.size / 2, CAMERA_Z, CAMERA_PITCH,
             math.degrees(math.atan(tan_v)), per_module, fx, per_module / 1.5,
             per_module * math.cos(math.pi / 4) / 1.5, per_module,
             per_module * math.cos(math.pi / 4), ', '.join(DEFAULT_STAGES)))
    for name, _ in METHODS:
        if name.startswith('report') or name.endswith('(default)'):
            print()
            print('## Detection rate (decoded frames / frames), %s' % name)
            print('| angle \\ distance (m) | ' + ' | '.join('%g' % d for d in DISTANCES) + ' |')
            print('|---|' + '---|' * len(DISTANCES))
            for ang in ANGLES:
                cells = []
                for d in DISTANCES:
                    n = total[(d, ang)]
                    cells.append('%d/%d' % (ok[name][(d, ang)], n) if n else '-')
                print('| %d deg | %s |' % (ang, ' | '.join(cells)))
    print()
    print('## Every method: reliable envelope and CPU cost')
    print('Envelope: per viewing angle, the distances (m) from the first to the last where at '
          'least 80 %% of the frames decoded (%d frames a cell), every distance in between too. '
          'ms: CPU per frame, RGB array in, symbols out, over the frames with a marker (median, '
          '95th percentile, maximum) and the empty ones (median).' % a.samples)
    print()
    print('| method | decoded, all | decoded, 0.5-3 m at 0-45 deg | wrong | envelope at >= 80 % '
          '(deg: m) | ms mean | ms median | ms p95 | ms max | ms empty |')
    print('|---|---|---|---|---|---|---|---|---|---|')
    issue = [(d, ang) for d in DISTANCES for ang in ANGLES if 0.5 <= d <= 3.0 and ang <= 45]
    n_issue = sum(total[c] for c in issue)
    for name, _ in METHODS:
        env = []
        for ang in ANGLES:
            good = [d for d in DISTANCES
                    if total[(d, ang)] and ok[name][(d, ang)] >= 0.8 * total[(d, ang)]]
            span = None
            if good:
                ds = [d for d in DISTANCES if total[(d, ang)]]
                i = j = ds.index(good[0])
                while j + 1 < len(ds) and ds[j + 1] in good:
                    j += 1
                span = '%.1f-%.1f' % (ds[i], ds[j])
            env.append('%d: %s' % (ang, span or '-'))
        decoded = sum(ok[name].values())
        in_issue = sum(ok[name][c] for c in issue)
        t = np.array(ms_marker[name])
        print('| %s | %d/%d (%.0f %%) | %.0f %% | %d | %s | %.1f | %.1f | %.1f | %.1f | %.1f |' % (
            name, decoded, n_marker, 100.0 * decoded / max(n_marker, 1),
            100.0 * in_issue / max(n_issue, 1), wrong[name], ', '.join(env),
            t.mean(), np.median(t), np.percentile(t, 95), t.max(),
            np.median(ms_empty[name]) if ms_empty[name] else float('nan')))
    print()
    print('In the node, cv_bridge + grey conversion of a 1280x720 rgb8 message adds %.1f ms.'
          % msg_ms)


def main():
    ap = argparse.ArgumentParser(description='QR detector benchmark: foreign frames with the '
                                 'anchors, and the simulator envelope')
    ap.add_argument('--part', choices=('foreign', 'sim', 'all'), default='all')
    ap.add_argument('--quick', action='store_true', help='a small subset of each part')
    a, rest = ap.parse_known_args()
    if a.part in ('foreign', 'all'):
        import bench_qr_foreign
        bench_qr_foreign.main(rest + (['--quick'] if a.quick else []))
        print()
    if a.part in ('sim', 'all'):
        sim_part([x for x in rest if not x.startswith(('--zxing', '--only', '--per-', '--before'))]
                 + (['--samples', '1', '--empty', '5'] if a.quick else []))


if __name__ == '__main__':
    main()
