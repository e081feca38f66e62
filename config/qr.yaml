# QR detector ("opencv" node) parameters. bench/bench_qr.py measures every choice below.
threshold: 50            # grey level of the report's binarisation (grey-scale, then binary)
# Stages tried in order on each region of dark pixels until one decodes:
#   binary     the report's: zbar on the threshold-50 binary image
#   grid       the symbol's module grid fitted to its function patterns, the modules read by
#              least squares, a clean symbol to zbar (the far markers: 1.3-3 px a module)
#   rectified  the marker's quadrilateral warped fronto-parallel, Otsu, zbar (angles, range)
#   upscaled   zbar on the grey region enlarged 2x (the farthest markers)
#   grey       zbar on the raw grey region (its own binarisation)
# [binary] alone is exactly the report's pipeline.
stages: [binary, grid]
roi: true                # scan regions of interest (~3 ms a frame), false = whole frames as the report (~15 ms)
pose_topic: /my_robot/odom   # read once per new marker, for the log line; empty = do not ask
pose_timeout: 0.5        # wall s to wait for that pose
stats_period: 60.0       # wall s between throughput log lines; 0 = never
