"""Each stage of the QR detector on foreign frames (bench/qr_frames.py: textures the
simulator never used, our own camera model, seeded degradations), and never a wrong read
on frames without a marker whatever the background."""
import os
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', '..', 'bench'))
import qr_frames  # noqa: E402

from progetto_esame.perception.detector import QRDetector  # noqa: E402
from progetto_esame.perception.stages import zxing_available  # noqa: E402

pytestmark = pytest.mark.skipif(not zxing_available(), reason='zxing-cpp not installed')
TEXTURES = {t.name: t for t in qr_frames.textures()}


def frame(condition, texture, distance, angle_deg, seed):
    return qr_frames.marker_frame(np.random.default_rng(seed), TEXTURES[texture], condition,
                                  distance, angle_deg)


def read(stages, f, **kw):
    return [s.data for s in QRDetector(stages=stages, **kw).detect_grey(f.grey)]


def test_zxing_stage_reads_what_the_threshold_50_cannot():
    """Dark grey ink on mid grey paper (no pixel <= 50): the report's stage and the grid
    read nothing, zxing (and so the default) reads it."""
    for seed in range(3):
        f = frame('low contrast', 'qrcode v2-Q', 2.0, 15, seed)
        assert read(['binary'], f, roi=False) == [] and read(['binary', 'grid'], f) == []
        assert read(['zxing'], f) == [f.text]
        assert read(list(QRDetector().stages), f) == [f.text]


def test_zoom_stage_reads_an_inverted_symbol():
    """A light-on-dark symbol: the report's stage, the grid and the whole-frame zxing
    stage (its inverted pass is off: it doubled its cost on every frame it reads
    nothing in) read nothing; zxing-cpp on the region (its inverted pass on) reads it."""
    for seed in range(3):
        f = frame('inverted', 'QR_4', 2.0, 0, seed)
        assert read(['binary'], f, roi=False) == [] and read(['binary', 'grid'], f) == []
        assert read(['zxing'], f) == []
        assert [(s.data, s.stage) for s in QRDetector().detect_grey(f.grey)] == [(f.text, 'zoom')]


@pytest.mark.parametrize('texture,distance,angle,seed', [('QR_3', 3.5, 30, 2),
                                                         ('QR_5', 3.5, 45, 1),
                                                         ('QR_1', 4.0, 15, 2)])
def test_zoom_stage_reads_far_markers_zxing_misses_whole(texture, distance, angle, seed):
    """A far marker's 1.5-2 px modules: zxing-cpp misses it on the whole frame and reads
    it on the region enlarged 2x; the default stops there (no grid fit)."""
    f = frame('clean', texture, distance, angle, seed)
    assert read(['zxing'], f) == []
    assert read(['zoom'], f) == [f.text]
    found = QRDetector().detect_grey(f.grey)
    assert [(s.data, s.stage) for s in found] == [(f.text, 'zoom')]
    # the outline mapped back to frame pixels: its centre within 0.15-0.68 px of the
    # rendered marker's (these three; a marker ~28 px wide); 1.5 px allowed
    x, y = found[0].centre
    cx, cy = f.corners.mean(axis=0)
    assert abs(x - cx) < 1.5 and abs(y - cy) < 1.5


@pytest.mark.parametrize('texture,distance,angle,seed', [('QR_5', 3.5, 45, 2),
                                                         ('QR_5', 3.0, 45, 2),
                                                         ('qrcode v2-L', 3.5, 30, 1),
                                                         ('qrcode v2-L', 4.0, 15, 3)])
def test_grid_stage_reads_far_oblique_markers_no_decoder_reads(texture, distance, angle, seed):
    """What neither zxing-cpp nor zxing-cpp on the enlarged region reads, the module grid
    does."""
    f = frame('clean', texture, distance, angle, seed)
    assert read(['zxing'], f) == [] and read(['zoom'], f) == []
    assert read(['grid'], f) == [f.text]
    found = QRDetector().detect_grey(f.grey)
    assert [(s.data, s.stage) for s in found] == [(f.text, 'grid')]


def test_clutter_does_not_hide_a_marker_from_the_default():
    for seed in range(3):
        f = frame('clutter', 'QR_6', 2.0, 15, seed)
        assert read(list(QRDetector().stages), f) == [f.text]


@pytest.mark.parametrize('background', qr_frames.EMPTY_BACKGROUNDS)
def test_no_marker_no_symbol_whatever_the_background(background):
    rng = np.random.default_rng(11)
    det = QRDetector(stages=['zxing', 'binary', 'grid', 'rectified', 'upscaled', 'grey'])
    for _ in range(3):
        assert det.detect_grey(qr_frames.empty_frame(rng, background).grey) == []


@pytest.mark.parametrize('seed', range(4))
def test_zoom_reads_an_inverted_symbol_merged_into_a_dark_area(seed):
    """A light-on-dark symbol inside a larger dark area (a dark panel): its dark paper
    merges with it, no region of a marker's size is left (or the frame is too dark for
    regions), and the zoom stage's inverted pass over the whole frame reads it, as
    zxing-cpp's own whole-frame inverted pass does."""
    import cv2
    rng = np.random.default_rng(seed)
    img = qr_frames.background(rng, 'plain')
    corners = qr_frames.marker_corners(2.0, 0.0, rng)
    x0, y0 = corners.min(0).astype(int) - 250
    x1, y1 = corners.max(0).astype(int) + 250
    cv2.rectangle(img, (int(x0), int(y0)), (int(x1), int(y1)), 30.0, -1)
    qr_frames.paste_marker(img, 255 - TEXTURES['QR_4'].image, corners, 25.0, 220.0)
    f = qr_frames.Frame(qr_frames._finish(rng, img, 'clean'), 'inverted', 'id4')
    assert read(['zxing'], f) == []
    det = QRDetector()
    assert [(s.data, s.stage) for s in det.detect_grey(f.grey)] == [('id4', 'zoom')]
    assert det._sized_regions == 0


def _count_zxing_calls(monkeypatch):
    """The detector's zxing-cpp calls, recorded (image shapes) while it still calls them."""
    from progetto_esame.perception import detector
    calls = []
    real = detector.zxing_decode

    def counting(grey, **kw):
        calls.append(grey.shape)
        return real(grey, **kw)
    monkeypatch.setattr(detector, 'zxing_decode', counting)
    return calls


def test_no_whole_frame_inverted_pass_without_dark_paper(monkeypatch):
    """The gate of the whole-frame inverted pass, rejecting: a frame with no dark pixel
    (a plain wall) has no light-on-dark symbol's dark paper, so after the zxing stage's
    pass nothing else runs zxing-cpp (the pass read nothing on such frames and cost
    0.3-1 ms each). Its passing side: test_whole_frame_inverted_pass_when_dark_paper_merged."""
    calls = _count_zxing_calls(monkeypatch)
    rng = np.random.default_rng(5)
    det = QRDetector()
    for _ in range(3):
        grey = qr_frames.empty_frame(rng, 'plain').grey
        assert not (grey <= det.threshold).any()
        del calls[:]
        assert det.detect_grey(grey) == []
        assert det._sized_regions == det._large_regions == 0
        assert calls == [grey.shape]                  # the zxing stage's pass only


def test_whole_frame_inverted_pass_when_dark_paper_merged(monkeypatch):
    """The same gate, passing: a light-on-dark symbol on a dark panel (no region of a
    marker's size, one larger) gets the inverted pass over the whole frame."""
    import cv2
    calls = _count_zxing_calls(monkeypatch)
    rng = np.random.default_rng(2)
    img = qr_frames.background(rng, 'plain')
    corners = qr_frames.marker_corners(2.5, 0.3, rng)
    x0, y0 = corners.min(0).astype(int) - 195      # a ~440 px panel: a region over a
    x1, y1 = corners.max(0).astype(int) + 195      # marker's size, under 25 % dark
    cv2.rectangle(img, (int(x0), int(y0)), (int(x1), int(y1)), 35.0, -1)
    qr_frames.paste_marker(img, 255 - TEXTURES['QR_7'].image, corners, 30.0, 215.0)
    f = qr_frames.Frame(qr_frames._finish(rng, img, 'clean'), 'inverted', 'id7')
    det = QRDetector()
    assert [s.data for s in det.detect_grey(f.grey)] == ['id7']
    assert det._sized_regions == 0 and det._large_regions >= 1
    assert calls.count(f.grey.shape) == 2             # the zxing stage's, the inverted one


def test_grid_outline_gate_rejects_a_line_and_passes_an_oblique_square():
    """The module grid's elongation gate: a dark line's outline (an empty cluttered
    frame's) is rejected before any correlation; a marker seen 60 deg off its normal
    (and one at 3 m the decoders miss) still gets its grid and decodes."""
    import cv2

    from progetto_esame.perception import module_grid
    from progetto_esame.perception.stages import marker_outline
    wall = np.full((100, 92), 150, np.uint8)
    cv2.line(wall, (52, 32), (36, 62), 20, 4)
    quad, paper = marker_outline(wall, 50)
    assert quad is not None
    module_grid.last_correlation = 'not computed'
    assert module_grid.fit_module_grid(wall, quad, paper) is None
    assert module_grid.last_correlation == 'not computed'
    for distance, seed in ((2.5, 1), (3.0, 0), (3.0, 1)):
        f = frame('clean', 'QR_5', distance, 60, seed)
        assert read(['zxing'], f) == []
        assert read(['grid'], f) == [f.text]


def test_second_grid_reading_only_for_small_modules(monkeypatch):
    """A grid whose first reading does not decode is refitted and read again only when
    its modules are under 2 px (where the refit's finer geometry matters): the reading
    forced to fail, a marker at 3.5 m (~1.1 px modules) is refitted, one at 1.5 m
    (~2.4 px) is not."""
    from progetto_esame.perception import detector
    refits = []
    real = detector.refit_module_grid

    def counting(grey, grid, dark):
        refits.append(grid.pixels_per_module())
        return real(grey, grid, dark)
    monkeypatch.setattr(detector, 'refit_module_grid', counting)
    monkeypatch.setattr(detector, 'zbar_decode', lambda image: [])
    far = frame('clean', 'QR_5', 3.5, 0, 1)
    assert read(['grid'], far) == [] and len(refits) == 1 and refits[0] < 2.0
    del refits[:]
    near = frame('clean', 'QR_5', 1.5, 15, 1)
    det = QRDetector(stages=['grid'])
    reads = []
    real_read = detector.read_modules

    def reading(grey, grid, **kw):
        reads.append(grid.pixels_per_module())
        return real_read(grey, grid, **kw)
    monkeypatch.setattr(detector, 'read_modules', reading)
    assert det.detect_grey(near.grey) == []
    assert len(reads) == 1 and reads[0] >= 2.0 and refits == []


def count_outlines(monkeypatch) -> list:
    """Wraps the detector's marker_outline so each call's crop shape is recorded: the
    list the grid's gates are checked on (no call: the gate rejected the region)."""
    from progetto_esame.perception import detector
    outlines = []
    real = detector.marker_outline

    def counting(crop, threshold):
        outlines.append(crop.shape)
        return real(crop, threshold)
    monkeypatch.setattr(detector, 'marker_outline', counting)
    return outlines


def test_grid_contrast_gate_rejects_a_dark_patch_and_passes_low_contrast_ink(monkeypatch):
    """The grid's contrast gate: a uniform dark patch (a wall darkened by a light
    gradient, sensor noise on it) gets no outline; a low contrast marker (ink 85-110 on
    paper 145-170, 35+ grey levels) does."""
    from progetto_esame.perception import detector
    outlines = count_outlines(monkeypatch)
    det = QRDetector(stages=['grid'])
    rng = np.random.default_rng(3)
    patch = np.clip(rng.normal(48, 1.5, (88, 88)), 0, 255).astype(np.uint8)
    assert det._stage('grid', patch, detector.binarize(patch, 50)) is None
    assert outlines == []
    # the faintest ink of the low contrast class on its darkest paper, nothing else in
    # the crop: 40 grey levels, with the bench's blur and noise
    img = np.full((qr_frames.HEIGHT, qr_frames.WIDTH), 145.0, np.float32)
    corners = qr_frames.marker_corners(1.5, 0.3, rng)
    qr_frames.paste_marker(img, TEXTURES['QR_2'].image, corners, 105.0, 145.0)
    grey = qr_frames._finish(rng, img, 'clean')
    x0, y0 = corners.min(0).astype(int) - 4
    x1, y1 = corners.max(0).astype(int) + 4
    crop = grey[y0:y1, x0:x1]
    det._stage('grid', crop, detector.binarize(crop, 50))
    assert outlines == [crop.shape]


@pytest.mark.parametrize('condition,distance,angle,seed', [('noise', 1.0, 60, 1),
                                                           ('clean', 1.0, 60, 1),
                                                           ('blur', 1.5, 45, 2)])
def test_grid_reads_a_near_oblique_marker_zxing_only_locates(condition, distance, angle, seed):
    """The located gate of a near marker's region (over 150 px), passing: zxing-cpp
    finds the symbol's finder patterns but cannot decode it; the grid then reads it."""
    f = frame(condition, 'QR_9', distance, angle, seed)
    assert read(['zxing'], f) == []
    det = QRDetector()
    assert [(s.data, s.stage) for s in det.detect_grey(f.grey)] == [(f.text, 'grid')]


def test_no_grid_on_a_barcode_label_zxing_does_not_locate(monkeypatch):
    """The same gate, rejecting: on a sheet of barcodes the largest region is a label
    over 150 px where zxing-cpp locates no symbol, whole or at half size, so the grid
    computes no outline there (and tries no other region)."""
    from progetto_esame.perception import detector
    outlines = count_outlines(monkeypatch)
    rng = np.random.default_rng(1)
    skipped = 0
    for _ in range(8):
        grey = qr_frames.empty_frame(rng, 'barcodes').grey
        regions = detector.candidate_regions(detector.binarize(grey), max_regions=8,
                                             max_merged=detector._MERGED_MAX_PX)
        sized = [r for r in regions if 16 <= max(r[2] - r[0], r[3] - r[1]) <= 400]
        del outlines[:]
        assert QRDetector().detect_grey(grey) == []
        if sized and max(sized[0][2] - sized[0][0], sized[0][3] - sized[0][1]) > 150:
            skipped += 1
            assert outlines == []
    assert skipped >= 3


def test_clutter_fragments_do_not_merge_past_a_markers_size():
    """Dark clusters are merged (a symbol's modules split by its light ones) only while
    the union stays within one marker's span: a chain of 20 clusters 30 px wide, 5 px
    apart (clutter's fragments) merges into one 695 px box without the bound, into
    boxes of at most 256 px with it; a marker at 1 m still gets one region holding all
    of it, and the whole default detector reads it."""
    from progetto_esame.perception.stages import _merge_boxes, binarize, candidate_regions
    chain = [[35.0 * k, 100.0, 35.0 * k + 30, 130.0] for k in range(20)]
    assert [b[2] - b[0] for b in _merge_boxes(chain, 0.3)] == [695.0]
    capped = _merge_boxes(chain, 0.3, 256)
    assert len(capped) > 1 and max(b[2] - b[0] for b in capped) <= 256
    assert sorted(b[0] for b in capped)[0] == 0.0 and max(b[2] for b in capped) == 695.0
    f = frame('clean', 'QR_3', 1.0, 0, 0)
    x0, y0, x1, y1 = candidate_regions(binarize(f.grey), max_merged=256)[0]
    (cx0, cy0), (cx1, cy1) = f.corners.min(0), f.corners.max(0)
    assert x0 <= cx0 and y0 <= cy0 and cx1 <= x1 and cy1 <= y1
    assert read(list(QRDetector().stages), f) == [f.text]
