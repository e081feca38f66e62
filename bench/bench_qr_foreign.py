"""The foreign-frames part of bench/bench_qr.py: this project's detector against the open
decoders (pyzbar, zxing-cpp, OpenCV's QRCodeDetector and wechat_qrcode) on the frames of
bench/qr_frames.py, every method on the same frames.

A frame is decoded when the method returns the marker's text; a wrong read is any
other text (on a frame without a marker: any text at all). CPU time is the process's
(time.process_time: every thread), grey frame in, texts out, OpenCV on one thread and
OpenBLAS on one thread (as the opencv node runs: ``--blas-threads 0`` leaves it as it
is; progetto_esame.common.blas).
"""
import argparse
import os
import sys
import time
from collections import defaultdict

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, '..', 'src'))
sys.path.insert(0, HERE)


def _methods(zxingcpp, before=''):
    """(name, function grey -> list of texts) of every method measured; ``before``: the
    path of an earlier qr_detection.py whose default detector is measured too."""
    import cv2
    from pyzbar import pyzbar

    from progetto_esame.perception.detector import QRDetector

    def zbar(g):
        return [d.data.decode('utf-8', 'replace')
                for d in pyzbar.decode(g, symbols=[pyzbar.ZBarSymbol.QRCODE])]

    def zxing(g):
        return [r.text for r in zxingcpp.read_barcodes(g, formats=zxingcpp.BarcodeFormat.QRCode)]

    qcd = cv2.QRCodeDetector()

    def opencv(g):
        text = qcd.detectAndDecode(g)[0]
        return [text] if text else []

    out = [('pyzbar, grey frame', zbar),
           ('zxing-cpp %s' % getattr(zxingcpp, '_bench_version', '?'), zxing),
           ('OpenCV QRCodeDetector', opencv)]
    if hasattr(cv2, 'wechat_qrcode_WeChatQRCode'):
        wechat = cv2.wechat_qrcode_WeChatQRCode()      # no CNN model files: its classic detector

        def wc(g):
            return list(wechat.detectAndDecode(g)[0])
        out.append(('OpenCV wechat_qrcode (no models)', wc))

    def ours(**kw):
        det = QRDetector(**kw)
        return lambda g: [s.data for s in det.detect_grey(g)]

    out.append(('report: threshold 50, zbar, whole frame', ours(stages=['binary'], roi=False)))
    if before:
        import importlib.util
        spec = importlib.util.spec_from_file_location('qr_detection_before', before)
        old = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(old)
        old_det = old.QRDetector()
        out.append(('before: %s default' % os.path.basename(before),
                    lambda g: [s.data for s in old_det.detect_grey(g)]))
    def zxing_one_pass(g):
        return [r.text for r in zxingcpp.read_barcodes(g, formats=zxingcpp.BarcodeFormat.QRCode,
                                                       try_downscale=False, try_invert=False)]

    out += [('zxing-cpp, one pass (no downscaled or inverted tries)', zxing_one_pass),
            ('binary + grid on ROI, no zxing', ours(stages=['binary', 'grid'])),
            ('zxing + binary', ours(stages=['zxing', 'binary'])),
            ('zxing + zoom, no grid', ours(stages=['zxing', 'zoom'])),
            ('zxing + grid, no zoom', ours(stages=['zxing', 'grid'])),
            ('detector (default: %s)' % ', '.join(QRDetector().stages), ours())]
    return out


def _load_zxing(path):
    """zxing-cpp, from ``path`` first when given (the PyPI wheel beside Debian's)."""
    if path:
        sys.path.insert(0, path)
    import zxingcpp
    version = getattr(zxingcpp, '__version__', '') or ''
    if not version:
        try:
            from importlib import metadata
            version = metadata.version('zxing-cpp')
        except Exception:
            version = 'Debian' if zxingcpp.__file__.startswith('/usr/lib') else '?'
    if zxingcpp.__file__.startswith('/usr/lib/python3/dist-packages'):
        version = '%s (Debian python3-zxing-cpp)' % version
    zxingcpp._bench_version = version
    return zxingcpp


def _cpu_ms(fn, grey) -> float:
    """CPU ms of ``fn(grey)``, the lower of two calls (one above 20 ms)."""
    best = float('inf')
    for _ in range(2):
        t = time.process_time()
        try:
            fn(grey)
        except Exception:
            pass
        best = min(best, 1e3 * (time.process_time() - t))
        if best > 20.0:
            break
    return best


def _repeat(frames, methods, anchor, runs, first_ms):
    """Times every method on the same frames ``runs`` times (the first is the main
    table's) and prints, for each run, the anchor's and each other method's mean over
    the frames with a marker, their ratio, and the worst frame without a marker per
    background; then the median, min and max of each column."""
    import qr_frames
    others = [n for n, _ in methods if n != anchor]
    bgs = ['empty ' + b for b in qr_frames.EMPTY_BACKGROUNDS]
    rows = []
    for run in range(runs):
        ms, worst = defaultdict(list), defaultdict(lambda: defaultdict(float))
        if run == 0:
            ms = first_ms
        for f in frames:
            for name, fn in methods:
                if run and f.text is not None:
                    ms[name].append(_cpu_ms(fn, f.grey))
                elif f.text is None:
                    worst[name][f.condition] = max(worst[name][f.condition],
                                                   _cpu_ms(fn, f.grey))
        z = float(np.mean(ms[anchor]))
        row = [z]
        for n in others:
            d = float(np.mean(ms[n]))
            row += [d, d / z] + [worst[n][b] for b in bgs]
        rows.append(row)
    print()
    print('## %d runs on the same frames (CPU ms; ratio: mean against %s; empty: the worst '
          'frame without a marker of each background); load average %.1f at the end'
          % (runs, anchor, os.getloadavg()[0]))
    head = ['%s mean' % anchor]
    for n in others:
        head += ['%s mean' % n, 'ratio'] + ['%s max' % b for b in bgs]
    print('| run | ' + ' | '.join(head) + ' |')
    print('|---|' + '---|' * len(head))
    for i, r in enumerate(rows):
        print('| %d | %s |' % (i + 1, ' | '.join(_cell(h, v) for h, v in zip(head, r))))
    arr = np.array(rows)
    for label, fn in (('median', np.median), ('min', np.min), ('max', np.max)):
        print('| %s | %s |' % (label, ' | '.join(_cell(h, v) for h, v in zip(head, fn(arr, 0)))))


def _cell(head, value) -> str:
    """One table cell: a ratio as 1.23x, a time in ms with 2 decimals."""
    return '%.2fx' % value if head == 'ratio' else '%.2f' % value


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--per-condition', type=int, default=60)
    ap.add_argument('--per-background', type=int, default=20)
    ap.add_argument('--seed', type=int, default=1)
    ap.add_argument('--quick', action='store_true', help='12 frames a condition, 5 a background')
    ap.add_argument('--zxing-path', default='', help='a folder holding another zxingcpp')
    ap.add_argument('--only', default='',
                    help='measure only the methods containing one of these (comma-separated)')
    ap.add_argument('--before', default='', help='an earlier qr_detection.py to measure too')
    ap.add_argument('--blas-threads', type=int, default=1,
                    help='OpenBLAS threads (1: as the opencv node runs; 0: leave as it is)')
    ap.add_argument('--repeat', type=int, default=1,
                    help='time the same frames this many times (each the lower of two '
                         'calls) and print one row a run, with the median and spread')
    a = ap.parse_args(argv)
    import cv2
    cv2.setNumThreads(1)
    if a.blas_threads > 0:
        from progetto_esame.common.blas import limit_blas_threads
        limit_blas_threads(a.blas_threads)
    import qr_frames
    zx = _load_zxing(a.zxing_path)
    n_c, n_b = (12, 5) if a.quick else (a.per_condition, a.per_background)
    t0 = time.monotonic()
    frames = qr_frames.frames(n_c, n_b, a.seed)
    only = a.only.split(',')
    methods = [m for m in _methods(zx, a.before) if any(o in m[0] for o in only)]
    ok = defaultdict(lambda: defaultdict(int))
    total = defaultdict(int)
    wrong = defaultdict(int)
    wrong_examples = defaultdict(list)
    ms = defaultdict(list)
    ms_empty = defaultdict(lambda: defaultdict(list))
    for f in frames:
        classes = [f.condition]
        if f.text is not None:
            classes.append('all with a marker')
            if f.distance >= 3.0:
                classes.append('far (3-4 m)')
            if f.angle_deg >= 45:
                classes.append('oblique (45-60 deg)')
        for c in classes:
            total[c] += 1
        for name, fn in methods:
            costs = []
            for _ in range(2):              # the lower of two runs (a loaded machine)
                t = time.process_time()
                try:
                    got = fn(f.grey)
                except Exception as e:      # an anchor raising counts as nothing read
                    got = []
                    wrong_examples[name].append('raised %s' % e)
                costs.append(1e3 * (time.process_time() - t))
                if costs[0] > 20.0:         # a slow method: once is enough
                    break
            dt = min(costs)
            if f.text is None:
                ms_empty[name][f.condition].append(dt)
                ms_empty[name]['all'].append(dt)
            else:
                ms[name].append(dt)
            bad = [x for x in got if x != f.text]
            if bad:
                wrong[name] += 1
                wrong_examples[name].append('%s %s: %r' % (f.condition, f.texture, bad))
            if f.text is not None and f.text in got:
                for c in classes:
                    ok[name][c] += 1
    conds = (list(qr_frames.CONDITIONS) + ['far (3-4 m)', 'oblique (45-60 deg)',
                                           'all with a marker'])
    n_marker = total['all with a marker']
    n_empty = len(frames) - n_marker
    print('# Foreign QR frames: %d with a marker (%d a condition; 1-4 m, 0-60 deg, textures: '
          'the original QR_1..QR_10, zbar\'s example and its inverted twin, 8 python3-qrcode '
          'symbols v1-4 EC L-H), %d without; seed %d; %.0f s wall; load average %.1f on %d '
          'cores' % (n_marker, n_c, n_empty, a.seed, time.monotonic() - t0,
                     os.getloadavg()[0], os.cpu_count()))
    print()
    print('## Decode rate per condition class (frames decoded / frames)')
    print('| method | ' + ' | '.join(conds) + ' | wrong reads |')
    print('|---|' + '---|' * (len(conds) + 1))
    for name, _ in methods:
        cells = ['%.0f %%' % (100.0 * ok[name][c] / max(total[c], 1)) for c in conds]
        print('| %s | %s | %d |' % (name, ' | '.join(cells), wrong[name]))
    print('| frames | %s | |' % ' | '.join(str(total[c]) for c in conds))
    print()
    print('## CPU per frame (ms): frames with a marker (mean, p95), without one (mean, max '
          'per background)')
    bgs = ['empty ' + b for b in qr_frames.EMPTY_BACKGROUNDS]
    print('| method | mean | p95 | empty: mean | ' + ' | '.join('%s max' % b for b in bgs) + ' |')
    print('|---|---|---|---|' + '---|' * len(bgs))
    for name, _ in methods:
        t = np.array(ms[name])
        e = ms_empty[name]
        print('| %s | %.1f | %.1f | %.1f | %s |' % (
            name, t.mean(), np.percentile(t, 95), np.mean(e['all']),
            ' | '.join('%.1f' % max(e[b]) if e[b] else '-' for b in bgs)))
    anchor = [n for n, _ in methods if n.startswith('zxing-cpp ')]
    if a.repeat > 1 and anchor:
        _repeat(frames, methods, anchor[0], a.repeat, ms)
    if anchor and ms[anchor[0]]:
        z = np.mean(ms[anchor[0]])
        print()
        print('CPU per frame with a marker against %s (mean %.2f ms): %s' % (
            anchor[0], z, ', '.join('%s %.2fx' % (n, np.mean(ms[n]) / z) for n, _ in methods
                                   if n.startswith(('detector', 'zxing +')))))
    for name, _ in methods:
        if wrong_examples[name]:
            print('wrong reads or errors of %s: %s' % (name, '; '.join(wrong_examples[name][:5])))


if __name__ == '__main__':
    main()
