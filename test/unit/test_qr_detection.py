"""The QR detector on frames rendered by the simulator (no ROS master), on synthetic
images, and the node's image conversion and newest-frame mailbox.

Envelope asserted: distance (horizontal, camera to marker centre) 0.7-2.0 m at 0-30 deg
off the marker's normal and 0.7-1.5 m at 45 deg, for id1, id2 and id3, the marker
centred or 0.3 rad off the optical axis; the report's own pipeline (whole frame,
threshold 50, zbar) at 0.7-1.0 m. bench/bench_qr.py samples more densely and further:
the default decodes at least 80 % of the frames up to 2.5 m head-on and at 30 deg, 2 m at
15 and 45 deg, about half of them at 3 m head-on. Not tested because not physically possible: closer than ~0.65 m the
marker's top is out of the level camera's view; from 2 m at 45 deg id2 cannot be seen
from inside room 2 (3 m deep, the marker 1.3 m from its south wall); beyond ~2.7 m
head-on (1.9 m at 45 deg) a module is under 2 pixels.
"""
import math
import threading
import time

import cv2
import numpy as np
import pytest

from progetto_esame.qr import qr_texture
from progetto_esame.qr_detection import (STAGES, ImageFormatError, QRDetector, candidate_regions,
                                         binarize, grey_image, markers_in_view, robot_fits,
                                         viewing_pose)
from progetto_esame.world import load_world

MARKERS = ('id1', 'id2', 'id3')
# (distance m, viewing angle deg, preferred bearing rad)
ENVELOPE = [(0.7, 0, 0.0), (1.4, 0, 0.3), (2.0, 0, -0.3),
            (0.7, 30, 0.3), (1.4, 30, 0.0), (2.0, 30, 0.0),
            (0.7, 45, 0.0), (1.1, 45, -0.3), (1.5, 45, 0.0)]
NEAR = [(0.7, 0, 0.0), (1.0, 0, 0.3), (0.7, 30, 0.3), (1.0, 30, -0.3), (0.7, 45, 0.0),
        (1.0, 45, 0.3)]

WORLD = load_world()


def feasible_pose(marker_id, distance, angle_deg, bearing):
    """A pose the robot can really take that sees the marker as asked: either side of the
    marker's normal, the preferred bearing first."""
    m = WORLD.marker(marker_id)
    for b in (bearing, 0.0, 0.3, -0.3):
        for sign in (1, -1):
            pose = viewing_pose(m, distance, sign * math.radians(angle_deg), b)
            seen = [v for v in markers_in_view(WORLD, pose) if v[0].id == marker_id]
            if robot_fits(WORLD, pose[0], pose[1]) and seen:
                return pose
    raise AssertionError('no feasible pose for %s at %.1f m, %d deg'
                         % (marker_id, distance, angle_deg))


@pytest.fixture(scope='module')
def sim():
    from progetto_esame.simulation import SimConfig, Simulation
    s = Simulation(WORLD, config=SimConfig(renderer='auto'))
    yield s
    s.close()


_frames = {}


def frame(sim, key, pose):
    """The camera image from ``pose`` (rendered once per module run)."""
    if key not in _frames:
        sim.set_pose(*pose)
        sim.step(10)
        _frames[key] = (sim.camera_image(), sim.link_pose('camera'))
    return _frames[key]


def marker_frame(sim, marker_id, d, a, b):
    return frame(sim, (marker_id, d, a, b), feasible_pose(marker_id, d, a, b))


def projected_centre(sim, marker_id, camera):
    """Pixel (u, v) of the marker's centre through the simulator's pinhole camera."""
    m = WORLD.marker(marker_id)
    pos, rot = camera
    fx, fy, cx, cy = sim.camera_intrinsics()
    p = np.array([m.x, m.y, m.height]) - pos
    fwd, left, up = rot[:, 0] @ p, rot[:, 1] @ p, rot[:, 2] @ p
    return cx - fx * left / fwd, cy - fy * up / fwd


# ------------------------------------------------------------------ envelope
@pytest.mark.parametrize('marker_id', MARKERS)
@pytest.mark.parametrize('d,a,b', ENVELOPE)
def test_default_detector_decodes_the_marker_over_the_envelope(sim, marker_id, d, a, b):
    img, camera = marker_frame(sim, marker_id, d, a, b)
    found = QRDetector().detect(img, 'rgb8')
    assert [s.data for s in found] == [marker_id]
    # the outline is where the marker is, whatever stage decoded it
    u, v = projected_centre(sim, marker_id, camera)
    cu, cv = found[0].centre
    size_px = 767.0 * 0.16 / d
    assert math.hypot(cu - u, cv - v) < max(6.0, 0.1 * size_px), (found[0], (u, v))


@pytest.mark.parametrize('marker_id', MARKERS)
@pytest.mark.parametrize('d,a,b', NEAR)
def test_report_pipeline_whole_frame_decodes_near_markers(sim, marker_id, d, a, b):
    """The report's pipeline exactly (grey, threshold 50, zbar on the whole frame), and the
    same on regions of interest (a pure speed-up: same symbols)."""
    img, _ = marker_frame(sim, marker_id, d, a, b)
    report = QRDetector(threshold=50, stages=['binary'], roi=False).detect(img)
    assert [s.data for s in report] == [marker_id]
    assert report[0].stage == 'binary'
    roi = QRDetector(threshold=50, stages=['binary'], roi=True).detect(img)
    assert [s.data for s in roi] == [marker_id]


def test_binary_stage_is_the_threshold_50_image(sim):
    """The report's stage decodes from the binary image alone: a frame whose dark pixels
    are kept and everything else turned white decodes the same."""
    img, _ = marker_frame(sim, 'id3', 1.0, 0, 0.0)
    grey = grey_image(img)
    assert set(np.unique(binarize(grey, 50))) == {0, 255}
    only_dark = np.where(grey <= 50, 0, 255).astype(np.uint8)
    assert [s.data for s in QRDetector(stages=['binary']).detect(only_dark, 'mono8')] == ['id3']


def test_markers_too_close_are_cut_and_not_reported_wrongly(sim):
    """At 0.5 m the top of the marker is above the camera's view: nothing (and certainly
    nothing wrong) is decoded, whatever the stages."""
    for marker_id in MARKERS:
        img, _ = frame(sim, (marker_id, 0.5, 0, 0.0), feasible_pose(marker_id, 0.5, 0, 0.0))
        grey = grey_image(img)
        assert (grey[0] < 50).any()          # the symbol's modules reach the top row
        assert QRDetector(stages=STAGES).detect(img) == []


def test_frames_without_a_marker_decode_nothing(sim):
    rng = np.random.default_rng(7)
    xmin, ymin, xmax, ymax = WORLD.bounds
    n = 0
    det = QRDetector(stages=STAGES)
    while n < 6:
        pose = (rng.uniform(xmin, xmax), rng.uniform(ymin, ymax), rng.uniform(-math.pi, math.pi))
        if not robot_fits(WORLD, pose[0], pose[1]) or markers_in_view(WORLD, pose, hfov=1.6):
            continue
        img, _ = frame(sim, ('empty', n), pose)
        assert det.detect(img) == [], pose
        n += 1


# ------------------------------------------------------------------ encodings
def test_every_supported_encoding_decodes_the_same(sim):
    rgb, _ = marker_frame(sim, 'id1', 1.5, 0, 0.3)
    bgr = rgb[:, :, ::-1].copy()
    alpha = np.full(rgb.shape[:2] + (1,), 255, np.uint8)
    images = {'rgb8': rgb, 'bgr8': bgr, 'rgba8': np.concatenate([rgb, alpha], 2),
              'bgra8': np.concatenate([bgr, alpha], 2),
              'mono8': cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)}
    det = QRDetector()
    for enc, img in images.items():
        assert np.array_equal(grey_image(img, enc), images['mono8']), enc
        assert [s.data for s in det.detect(img, enc)] == ['id1'], enc


@pytest.mark.parametrize('encoding',
                         ['mono16', '16UC1', '32FC1', 'bayer_rggb8', 'yuv422', '8UC3', ''])
def test_unsupported_encodings_are_refused_with_the_reason(encoding):
    img = np.zeros((720, 1280, 3), np.uint8)
    with pytest.raises(ImageFormatError, match='unsupported encoding'):
        QRDetector().detect(img, encoding)


@pytest.mark.parametrize('img,encoding,why', [
    (np.zeros((0, 0, 3), np.uint8), 'rgb8', 'empty'),
    (np.zeros((720, 0), np.uint8), 'mono8', 'empty'),
    (np.zeros((720, 1280, 4), np.uint8), 'rgb8', 'shape'),
    (np.zeros((720, 1280, 3), np.uint8), 'mono8', 'shape'),
    (np.zeros((720, 1280, 3), np.uint16), 'rgb8', 'uint8'),
    (np.zeros((1280 * 720 * 3,), np.uint8), 'rgb8', 'shape'),
])
def test_bad_arrays_are_refused_with_the_reason(img, encoding, why):
    with pytest.raises(ImageFormatError, match=why):
        grey_image(img, encoding)


# ------------------------------------------------------------------ synthetic images
def paste(canvas, text, x, y, ppm=4):
    """Pastes the QR marker of ``text`` (the simulator's texture) at (x, y)."""
    tex = qr_texture(text, pixels_per_module=ppm)
    canvas[y:y + tex.shape[0], x:x + tex.shape[1]] = tex
    return canvas


def test_two_markers_in_one_frame_are_both_decoded_with_their_positions():
    img = paste(paste(np.full((720, 1280), 160, np.uint8), 'id1', 100, 200), 'id3', 900, 400)
    regions = candidate_regions(binarize(img))
    assert len(regions) == 2
    found = sorted(QRDetector().detect(img, 'mono8'), key=lambda s: s.centre[0])
    assert [s.data for s in found] == ['id1', 'id3']
    half = 23 * 4 / 2.0
    assert found[0].centre == pytest.approx((100 + half, 200 + half), abs=4)
    assert found[1].centre == pytest.approx((900 + half, 400 + half), abs=4)


def test_a_dark_frame_is_scanned_whole():
    """More than max_dark_fraction dark pixels: no regions, zbar on the whole frame."""
    img = np.zeros((720, 1280), np.uint8)
    img[:, 640:] = 200
    paste(img, 'room 2 marker', 800, 300)
    assert np.count_nonzero(binarize(img) == 0) > 0.25 * img.size
    found = QRDetector().detect(img, 'mono8')
    assert [s.data for s in found] == ['room 2 marker']
    assert found[0].stage == 'binary'


def test_threshold_is_a_parameter_and_changes_the_binary_image():
    """A dim marker (dark modules at grey 70): invisible to the report's threshold 50,
    decoded at threshold 100."""
    img = np.full((720, 1280), 200, np.uint8)
    paste(img, 'id2', 500, 300)
    img[img == 0] = 70
    assert QRDetector(threshold=50, stages=['binary']).detect(img, 'mono8') == []
    assert [s.data for s in QRDetector(threshold=100, stages=['binary']).detect(img, 'mono8')] \
        == ['id2']


def test_bad_detector_parameters_are_refused():
    with pytest.raises(ValueError, match='stages'):
        QRDetector(stages=['binary', 'magic'])
    with pytest.raises(ValueError, match='stages'):
        QRDetector(stages=[])
    with pytest.raises(ValueError, match='threshold'):
        QRDetector(threshold=300)


# ------------------------------------------------------------------ the node's pieces
def image_msg(array, encoding, step=None):
    from sensor_msgs.msg import Image
    h, w = array.shape[:2]
    row = array[0].nbytes
    step = step or row
    data = np.zeros((h, step), np.uint8)
    data[:, :row] = array.reshape(h, row)
    return Image(height=h, width=w, encoding=encoding, step=step, data=data.tobytes())


@pytest.fixture(scope='module')
def bridge():
    from cv_bridge import CvBridge
    return CvBridge()


def test_node_converts_every_supported_message_encoding(sim, bridge):
    from progetto_esame.nodes.qr_detector import grey_from_msg
    rgb, _ = marker_frame(sim, 'id2', 1.5, 30, 0.0)
    grey = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
    bgr = rgb[:, :, ::-1].copy()
    for arr, enc in ((rgb, 'rgb8'), (bgr, 'bgr8'), (cv2.cvtColor(rgb, cv2.COLOR_RGB2RGBA), 'rgba8'),
                     (cv2.cvtColor(bgr, cv2.COLOR_BGR2BGRA), 'bgra8'), (grey, 'mono8')):
        assert np.array_equal(grey_from_msg(image_msg(arr, enc), bridge), grey), enc
    # rows padded beyond width * 3 bytes (a legal step) convert too
    assert np.array_equal(grey_from_msg(image_msg(rgb, 'rgb8', step=3848), bridge), grey)
    decoded = QRDetector().detect_grey(grey_from_msg(image_msg(rgb, 'rgb8'), bridge))
    assert [s.data for s in decoded] == ['id2']


def test_node_refuses_bad_messages_with_the_reason(bridge):
    from sensor_msgs.msg import Image
    from progetto_esame.nodes.qr_detector import grey_from_msg
    ok = image_msg(np.zeros((720, 1280, 3), np.uint8), 'rgb8')
    short = Image(height=720, width=1280, encoding='rgb8', step=3840, data=ok.data[:-10])
    small_step = Image(height=720, width=1280, encoding='rgb8', step=1280, data=ok.data)
    empty = Image(height=0, width=0, encoding='rgb8', step=0, data=b'')
    mono16 = Image(height=720, width=1280, encoding='mono16', step=2560, data=bytes(2560 * 720))
    for msg, why in ((short, 'corrupt'), (small_step, 'corrupt'), (empty, 'empty'),
                     (mono16, 'unsupported encoding')):
        with pytest.raises(ImageFormatError, match=why):
            grey_from_msg(msg, bridge)


def test_latest_frame_keeps_only_the_newest():
    from progetto_esame.nodes.qr_detector import LatestFrame
    box = LatestFrame()
    for i in range(3):
        box.put(i)
    assert box.take(0.1) == 2
    assert (box.received, box.dropped) == (3, 2)
    t = time.monotonic()
    assert box.take(0.1) is None
    assert time.monotonic() - t >= 0.09
    # a consumer waiting on an empty box wakes up with the next frame
    got = []
    th = threading.Thread(target=lambda: got.append(box.take(5.0)))
    th.start()
    time.sleep(0.05)
    box.put('frame')
    th.join(2.0)
    assert got == ['frame'] and box.dropped == 2


def test_stages_parameter_parsing():
    from progetto_esame.nodes.qr_detector import parse_stages
    assert parse_stages('binary, rectified upscaled') == ('binary', 'rectified', 'upscaled')
    assert parse_stages(['binary', 'grey']) == ('binary', 'grey')
    assert parse_stages('binary') == ('binary',)
