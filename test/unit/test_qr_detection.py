"""The QR detector on frames rendered by the simulator (no ROS master), on synthetic
images, and the node's image conversion and newest-frame mailbox.

Envelope asserted: distance (horizontal, camera to marker centre) 0.5-3.0 m at 0, 15,
30 and 45 deg off the marker's normal, for id1, id2 and id3, the marker centred or
0.3 rad off the optical axis; the report's own pipeline (whole frame, threshold 50,
zbar) at 0.5-1.0 m (0.5-0.7 m at 45 deg). Both hold with the EGL and the TinyRenderer
frames. Room 2 is too small to see id2 from 2 m or more at 45 deg from
inside it, so those frames show id2's symbol on id1's wall (the world with the two
texts swapped). bench/bench_qr.py samples more densely and further. Not tested because
not possible: closer than ~0.4 m the top of the marker is out of the camera's view
(0.25 rad pitch, 25 deg vertical half-FOV); beyond ~3.5 m at 45 deg a module is under
one pixel wide.
"""
import contextlib
import copy
import math
import threading
import time

import cv2
import numpy as np
import pytest

from progetto_esame.common.params import MISSING
from progetto_esame.common.world import load_world
from progetto_esame.perception.detector import STAGES, QRDetector
from progetto_esame.perception.module_grid import (
    ModuleGrid,
    fit_module_grid,
    module_image,
    qr_function_patterns,
    read_modules,
    refit_module_grid,
)
from progetto_esame.perception.stages import (
    ImageFormatError,
    binarize,
    candidate_regions,
    grey_image,
    marker_quad,
    zbar_decode,
)
from progetto_esame.sim.markers import qr_modules, qr_texture
from progetto_esame.sim.viewing import markers_in_view, robot_fits, viewing_pose

MARKERS = ('id1', 'id2', 'id3')
# (distance m, viewing angle deg, preferred bearing rad)
ENVELOPE = [(0.5, 0, 0.0), (1.0, 0, 0.3), (2.0, 0, -0.3), (3.0, 0, 0.0),
            (0.5, 15, 0.3), (1.5, 15, 0.0), (3.0, 15, -0.3),
            (0.5, 30, 0.3), (1.0, 30, 0.0), (2.0, 30, 0.0), (3.0, 30, 0.3),
            (0.5, 45, 0.0), (1.0, 45, -0.3), (1.5, 45, 0.0), (2.0, 45, 0.3), (2.5, 45, 0.0),
            (3.0, 45, 0.0)]
NEAR = [(0.5, 0, 0.0), (0.7, 0, 0.0), (1.0, 0, 0.3), (0.5, 30, 0.0), (0.7, 30, 0.3),
        (1.0, 30, -0.3), (0.5, 45, 0.3), (0.7, 45, 0.0)]

WORLD = load_world()


def swapped_world(world, a='id1', b='id2'):
    """A copy of ``world`` with the texts of markers ``a`` and ``b`` swapped."""
    w = copy.deepcopy(world)
    ma, mb = w.marker(a), w.marker(b)
    ma.id, mb.id = b, a
    return w


SWAPPED = swapped_world(WORLD)


def feasible_pose(marker_id, distance, angle_deg, bearing, world=WORLD):
    """A pose the robot can really take that sees the marker as asked: either side of the
    marker's normal, the preferred bearing first."""
    m = world.marker(marker_id)
    for b in (bearing, 0.0, 0.3, -0.3):
        for sign in (1, -1):
            pose = viewing_pose(m, distance, sign * math.radians(angle_deg), b)
            seen = [v for v in markers_in_view(world, pose) if v[0].id == marker_id]
            if robot_fits(world, pose[0], pose[1]) and seen:
                return pose
    raise AssertionError('no feasible pose for %s at %.1f m, %d deg'
                         % (marker_id, distance, angle_deg))


@pytest.fixture(scope='module')
def sim():
    from progetto_esame.sim.simulation import SimConfig, Simulation
    s = Simulation(WORLD, config=SimConfig(renderer='auto'))
    yield s
    s.close()


@contextlib.contextmanager
def markers_swapped(sim, a='id1', b='id2'):
    """``sim`` with the quads of markers ``a`` and ``b`` swapped (as in SWAPPED), then
    put back."""
    ma, mb = WORLD.marker(a), WORLD.marker(b)
    try:
        sim.place_marker(a, mb.x, mb.y, mb.height, mb.facing)
        sim.place_marker(b, ma.x, ma.y, ma.height, ma.facing)
        yield
    finally:
        sim.place_marker(a, ma.x, ma.y, ma.height, ma.facing)
        sim.place_marker(b, mb.x, mb.y, mb.height, mb.facing)


_frames = {}


def frame(sim, key, pose):
    """The camera image from ``pose`` (rendered once per module run)."""
    key = (id(sim),) + tuple(key)
    if key not in _frames:
        sim.set_pose(*pose)
        sim.step(10)
        _frames[key] = (sim.camera_image(), sim.link_pose('camera'))
    return _frames[key]


def marker_frame(sim, marker_id, d, a, b, world=WORLD):
    return frame(sim, (marker_id, d, a, b), feasible_pose(marker_id, d, a, b, world))


def projected_centre(sim, world, marker_id, camera):
    """Pixel (u, v) of the marker's centre through the simulator's pinhole camera."""
    m = world.marker(marker_id)
    pos, rot = camera
    fx, fy, cx, cy = sim.camera_intrinsics()
    p = np.array([m.x, m.y, m.height]) - pos
    fwd, left, up = rot[:, 0] @ p, rot[:, 1] @ p, rot[:, 2] @ p
    return cx - fx * left / fwd, cy - fy * up / fwd


# ------------------------------------------------------------------ envelope
@pytest.mark.parametrize('marker_id', MARKERS)
@pytest.mark.parametrize('d,a,b', ENVELOPE)
def test_default_detector_decodes_the_marker_over_the_envelope(sim, marker_id, d, a, b):
    world = WORLD
    try:
        feasible_pose(marker_id, d, a, b)
    except AssertionError:          # id2 far and oblique: room 2 is too small
        assert marker_id == 'id2' and a == 45 and d >= 2.0
        world = SWAPPED
    if world is SWAPPED:
        with markers_swapped(sim):
            img, camera = frame(sim, ('swapped', marker_id, d, a, b),
                                feasible_pose(marker_id, d, a, b, world))
    else:
        img, camera = marker_frame(sim, marker_id, d, a, b)
    found = QRDetector().detect(img, 'rgb8')
    assert [s.data for s in found] == [marker_id]
    # the outline is where the marker is, whatever stage decoded it
    u, v = projected_centre(sim, world, marker_id, camera)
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
    """At 0.3 m the top of the marker is above the camera's view: nothing (and certainly
    nothing wrong) is decoded, whatever the stages."""
    for marker_id in MARKERS:
        img, _ = frame(sim, (marker_id, 0.3, 0, 0.0), feasible_pose(marker_id, 0.3, 0, 0.0))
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
    found = QRDetector(stages=['binary', 'grid']).detect(img, 'mono8')
    assert [s.data for s in found] == ['room 2 marker']
    assert found[0].stage == 'binary'
    # the default reads it with zxing-cpp, its first stage, on the whole frame anyway
    assert [(s.data, s.stage) for s in QRDetector().detect(img, 'mono8')] == [('room 2 marker',
                                                                              'zxing')]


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


# ------------------------------------------------------------------ the module grid stage
# texts of QR versions 1 to 4 at error correction M (qrcode picks the smallest version)
VERSION_TEXTS = {1: 'id1', 2: 'marker of room 2', 3: 'the marker of room number three',
                 4: 'a longer marker text, of QR version four: 0123456789'}


@pytest.mark.parametrize('version', sorted(VERSION_TEXTS))
def test_function_patterns_are_those_of_real_symbols(version):
    """Every module qr_function_patterns calls known is the same in real symbols of that
    version, whatever they encode."""
    dark, known = qr_function_patterns(version)
    n = 17 + 4 * version
    assert dark.shape == known.shape == (n, n)
    assert 0.15 < known.mean() < 0.5 and not (dark & ~known).any()
    texts = [VERSION_TEXTS[version], VERSION_TEXTS[version][::-1], VERSION_TEXTS[version] + '?']
    for text in texts:
        symbol = qr_modules(text, border=0)
        assert symbol.shape == (n, n), text
        assert np.array_equal(symbol[known], dark[known]), text
    # and the data modules do differ between texts
    assert not np.array_equal(qr_modules(texts[0], 0)[~known], qr_modules(texts[1], 0)[~known])
    with pytest.raises(ValueError, match='version'):
        qr_function_patterns(7)


def test_module_image_decodes():
    for text in VERSION_TEXTS.values():
        img = module_image(qr_modules(text, border=0))
        assert [d.data.decode() for d in zbar_decode(img)] == [text]


def render_marker(text, pixels_per_module, tilt=0.0, rotation=0.0, wall=120, paper=230,
                  supersample=8):
    """A grey image of the printed marker (the simulator's texture, light paper on a
    wall), area-sampled like a filtered texture: ``pixels_per_module`` across the
    middle, the right edge ``tilt`` x shorter than the left (seen obliquely), turned by
    ``rotation`` rad. Returns the image and the true module -> image homography."""
    n = qr_modules(text, border=0).shape[0]
    h = w = int(1.6 * (n + 2) * pixels_per_module) + 40
    half = 0.5 * (n + 2) * pixels_per_module
    cx, cy = 0.5 * w, 0.5 * h
    left, right = half * (1 + tilt / 2), half * (1 - tilt / 2)
    quad = np.array([[-half, -left], [half, -right], [half, right], [-half, left]])
    c, s = math.cos(rotation), math.sin(rotation)
    quad = quad @ np.array([[c, s], [-s, c]]) + [cx, cy]
    # module coordinates of the paper's corners: the one-module border around the symbol
    paper_uv = np.float32([[-1, -1], [n + 1, -1], [n + 1, n + 1], [-1, n + 1]])
    m_to_img = cv2.getPerspectiveTransform(paper_uv, quad.astype(np.float32))
    tex = qr_texture(text, pixels_per_module=16, border=1).astype(np.float32)
    tex = np.where(tex > 0, paper, 5).astype(np.float32)
    # texture pixel -> module coordinates, then -> supersampled image pixels
    t_to_m = np.array([[1 / 16.0, 0, 0.5 / 16 - 1], [0, 1 / 16.0, 0.5 / 16 - 1], [0, 0, 1]])
    k = float(supersample)
    up = np.array([[k, 0, 0.5 * k - 0.5], [0, k, 0.5 * k - 0.5], [0, 0, 1]])
    big = cv2.warpPerspective(tex, up @ m_to_img @ t_to_m, (w * supersample, h * supersample),
                              flags=cv2.INTER_LINEAR, borderValue=wall)
    img = cv2.resize(big, (w, h), interpolation=cv2.INTER_AREA)
    return np.clip(img, 0, 255).astype(np.uint8), m_to_img


@pytest.mark.parametrize('version', [1, 2])
@pytest.mark.parametrize('ppm,tilt,rotation', [(1.4, 0.0, 0.0), (1.6, 0.25, 0.05),
                                               (2.2, 0.3, -0.1), (5.0, 0.2, 0.3)])
def test_grid_fit_finds_the_true_modules(version, ppm, tilt, rotation):
    """Down to 1.4 px per module, seen obliquely: the fitted grid is within a fifth of a
    module of the truth everywhere and reads the symbol's modules, where the report's
    zbar alone decodes nothing."""
    text = VERSION_TEXTS[version]
    img, m_to_img = render_marker(text, ppm, tilt, rotation)
    quad = marker_quad(img)
    assert quad is not None
    grid = fit_module_grid(img, quad)
    assert grid is not None and grid.version == version
    n = grid.size
    uv = np.stack(np.meshgrid(np.linspace(0, n, 5), np.linspace(0, n, 5)), -1).reshape(-1, 2)
    truth = cv2.perspectiveTransform(uv.reshape(-1, 1, 2), m_to_img).reshape(-1, 2)
    err = np.hypot(*(grid.to_image(uv) - truth).T).max()
    assert err < 0.2 * ppm, err
    assert grid.function_error < 0.02
    read = read_modules(img, grid)
    symbol = qr_modules(text, border=0)
    assert np.mean(read != symbol) < 0.01
    found = QRDetector(stages=['grid']).detect(img, 'mono8')
    assert [s.data for s in found] == [text] and found[0].stage == 'grid'
    if ppm < 2:
        assert QRDetector(stages=['binary'], roi=False).detect(img, 'mono8') == []


def test_refit_on_the_whole_symbol_moves_a_grid_to_the_truth():
    """A grid a third of a module off is pulled back by refitting on every module."""
    ppm = 1.6
    img, m_to_img = render_marker('id1', ppm, 0.2, 0.05)
    grid = fit_module_grid(img, marker_quad(img))
    n = grid.size
    uv = np.stack(np.meshgrid(np.linspace(0, n, 5), np.linspace(0, n, 5)), -1).reshape(-1, 2)
    truth = cv2.perspectiveTransform(uv.reshape(-1, 1, 2), m_to_img).reshape(-1, 2)

    def error(g):
        return np.hypot(*(g.to_image(uv) - truth).T).max()

    shift = np.array([[1, 0, 0.35], [0, 1, -0.3], [0, 0, 1]])
    off = ModuleGrid(grid.version, shift @ grid.homography, 1.0)
    assert error(off) > 0.4 * ppm
    refit = refit_module_grid(img, off, qr_modules('id1', border=0))
    assert error(refit) < 0.2 * ppm


def test_grid_stage_finds_nothing_in_a_pattern_that_is_not_a_symbol():
    rng = np.random.default_rng(3)
    img = np.full((160, 200), 120, np.uint8)
    blocks = np.kron(rng.random((23, 23)) < 0.5, np.ones((2, 2), bool))
    img[34:80, 50:96] = np.where(blocks, 5, 230)
    quad = marker_quad(img)
    assert quad is not None
    grid = fit_module_grid(img, quad)
    assert grid is None or grid.function_error > 0.05
    assert QRDetector(stages=['grid']).detect(img, 'mono8') == []
    # outlines no symbol fits in: a point, a line, not finite
    for bad in ([[10, 10]] * 4, [[10, 10], [20, 10], [30, 10], [40, 10]],
                [[np.nan, 0], [1, 0], [1, 1], [0, 1]]):
        assert fit_module_grid(img, np.float32(bad)) is None


def test_a_moved_marker_quad_is_rendered_where_it_was_placed(sim):
    """Simulation.place_marker moves the quad: id2's symbol seen on id1's wall (as the
    envelope test does for the views room 2 is too small for), and put back."""
    m1 = WORLD.marker('id1')
    pose = feasible_pose('id1', 1.0, 0, 0.0)
    with markers_swapped(sim):
        sim.set_pose(*pose)
        sim.step(2)
        assert [s.data for s in QRDetector().detect(sim.camera_image())] == ['id2']
    sim.set_pose(*pose)
    sim.step(2)
    assert [s.data for s in QRDetector().detect(sim.camera_image())] == ['id1']
    with pytest.raises(KeyError, match='id7'):
        sim.place_marker('id7', m1.x, m1.y, m1.height, m1.facing)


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
    for msg, why in ((short, 'corrupt'), (small_step, 'narrower than a row of 1280 pixels'), (empty, 'empty'),
                     (mono16, 'unsupported encoding')):
        with pytest.raises(ImageFormatError, match=why):
            grey_from_msg(msg, bridge)


def test_latest_frame_keeps_only_the_newest():
    from progetto_esame.perception.detector import LatestFrame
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
    from progetto_esame.perception.detector import parse_stages
    assert parse_stages('binary, rectified upscaled') == ('binary', 'rectified', 'upscaled')
    assert parse_stages(['binary', 'grey']) == ('binary', 'grey')
    assert parse_stages('binary') == ('binary',)


# ------------------------------------------------------------------ robustness
# a start homography (image -> template pixels) whose first Gauss-Newton step leaves no
# image pixel on the template: cv2.remap was called with an empty map and raised
# "(-215:Assertion failed) !_map1.empty() in function 'remap'" (seen in a mission)
EMPTY_MAP_START = np.array([[8.91597965e-03, -9.57060615e-01, -2.35438452e+01],
                            [1.21324336e+00, 7.14269157e-01, -3.61543390e+01],
                            [-2.19105430e-02, -2.27257701e-02, 1.0]])


def test_grid_refinement_that_leaves_the_template_does_not_reach_remap():
    from progetto_esame.perception import module_grid
    g = np.random.default_rng(0).random((120, 160)).astype(np.float32)
    # the reproduction: this start leaves no pixel on the template (no remap call at all)
    assert module_grid._sample(g, np.zeros(0), np.zeros(0), cv2.INTER_LINEAR).size == 0
    out = module_grid._refine_homography(g, EMPTY_MAP_START, module_grid._grid_template(1))
    assert out is None or np.isfinite(out).all()


def test_a_stage_that_raises_is_skipped_and_counted(monkeypatch):
    """One stage failing on one region cannot raise through detect(): the next stage
    still decodes and the failure is counted with its reason."""
    img = paste(np.full((400, 400), 160, np.uint8), 'id1', 100, 100)
    det = QRDetector(stages=['grid', 'binary'])

    def broken(*a, **k):
        raise cv2.error('simulated failure')

    from progetto_esame.perception import detector
    monkeypatch.setattr(detector, 'fit_module_grid', broken)
    assert [s.data for s in det.detect(img, 'mono8')] == ['id1']
    assert det.stage_errors >= 1 and 'grid stage' in det.last_stage_error


def test_node_parameters_follow_the_policy():
    from progetto_esame.common.params import ParamError, fill_params
    from progetto_esame.perception.detector import DEFAULT_STAGES, QRParams
    p = fill_params(QRParams, lambda k: {}.get(k, MISSING))
    assert (p.threshold, p.stages, p.roi) == (50, DEFAULT_STAGES, True)
    p = fill_params(QRParams, lambda k: {'stages': 'binary'}.get(k, MISSING))
    assert p.stages == ('binary',)
    for bad, name in (({'threshold': 300}, 'threshold'), ({'threshold': 'x'}, 'threshold'),
                      ({'stages': ['binary', 'magic']}, 'stages'), ({'stages': []}, 'stages'),
                      ({'pose_timeout': 0.0}, 'pose_timeout'),
                      ({'stats_period': float('nan')}, 'stats_period')):
        with pytest.raises(ParamError, match=name):
            fill_params(QRParams, lambda k, bad=bad: bad.get(k, MISSING))


def test_histogram_percentile_is_numpys_inverted_cdf():
    from progetto_esame.perception.stages import percentile_u8
    rng = np.random.default_rng(4)
    for _ in range(20):
        a = rng.integers(0, 256, (int(rng.integers(1, 200)), int(rng.integers(1, 200))),
                         dtype=np.uint8)
        for q in (2.0, 50.0, 98.0):
            assert percentile_u8(a, q) == np.percentile(a, q, method='inverted_cdf')
