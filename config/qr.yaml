# QR detector ("opencv" node) parameters (perception.detector.QRParams: the defaults are
# these). bench/bench_qr.py measures every choice below.
threshold: 50            # grey level of the report's binarisation (grey-scale, then binary)
# Stages, in order: zxing on the whole frame; when it reads nothing, the others on each
# region of dark pixels until one decodes (the default [zxing, zoom, grid]: after them,
# binary decodes no foreign frame more, bench/bench_qr.py):
#   zxing      zxing-cpp (PyPI 3.1.1) on the grey frame: local-average binarisation, one
#              pass (no downscaled or inverted tries: they read no frame more there)
#   zoom       zxing-cpp on the region enlarged 2x (bicubic, at most 300 px), inverted
#              symbols too; the 2 regions with most dark cells (far markers: 1.5-2 px a
#              module become 3-4)
#   binary     the report's: zbar on the threshold-50 binary image
#   grid       the symbol's module grid fitted to its function patterns, the modules read by
#              least squares, a clean symbol to zbar (the far markers: 1.3-3 px a module);
#              one region a frame, refined only when the function patterns correlate
#   rectified  the marker's quadrilateral warped fronto-parallel, Otsu, zbar
#   upscaled   zbar on the grey region enlarged 2x
#   grey       zbar on the raw grey region (its own binarisation)
# [binary] alone is exactly the report's pipeline (with roi: false, the report's whole frame).
stages: [zxing, zoom, grid]
roi: true                # scan regions of interest, false = whole frames as the report
pose_topic: /my_robot/odom   # read once per new marker, for the log line; empty = do not ask
pose_timeout: 0.5        # wall s to wait for that pose
stats_period: 60.0       # wall s between throughput log lines; 0 = never
