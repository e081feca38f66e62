"""Map files in map_server's format: pgm + yaml, atomic writes, fallback folders (no ROS)."""
import os

import numpy as np
import pytest
import yaml

from progetto_esame.common import map_io
from progetto_esame.common.map_io import (
    MapData,
    MapFileError,
    grid_to_pgm,
    load_map,
    save_map,
    save_map_with_fallback,
)


def sample_grid():
    """4 rows x 5 cols with every kind of value; row 0 is the bottom (y = origin)."""
    data = np.array([[-1, 0, 25, 26, 64],
                     [65, 100, 0, 0, -1],
                     [0, 0, 100, 100, 100],
                     [50, -1, -1, 10, 99]], dtype=np.int8)
    return MapData(data, 0.05, (-1.0, -2.5, 0.0))


def test_pgm_values_are_map_savers():
    img = grid_to_pgm(sample_grid().data)
    # rows flipped: the image's first row is the grid's top (last) row
    assert img[0].tolist() == [205, 205, 205, 254, 0]
    assert img[3].tolist() == [205, 254, 254, 205, 205]
    assert img[2].tolist() == [0, 0, 254, 254, 205]
    assert img.dtype == np.uint8


def test_files_written(tmp_path):
    pgm, yml = save_map(str(tmp_path), 'map', sample_grid())
    assert pgm == str(tmp_path / 'map.pgm') and yml == str(tmp_path / 'map.yaml')
    raw = open(pgm, 'rb').read()
    assert raw.startswith(b'P5\n')
    header_end = raw.index(b'255\n') + 4
    assert b'5 4\n' in raw[:header_end]
    body = np.frombuffer(raw[header_end:], np.uint8)
    assert body.size == 20
    assert np.array_equal(body.reshape(4, 5), grid_to_pgm(sample_grid().data))
    meta = yaml.safe_load(open(yml))
    assert meta == {'image': 'map.pgm', 'resolution': 0.05, 'origin': [-1.0, -2.5, 0.0],
                    'negate': 0, 'occupied_thresh': 0.65, 'free_thresh': 0.196}
    assert sorted(os.listdir(tmp_path)) == ['map.pgm', 'map.yaml']    # no temp files left


def test_round_trip_as_map_server_reads_it(tmp_path):
    g = sample_grid()
    _, yml = save_map(str(tmp_path), 'map', g)
    back = load_map(yml)
    expected = np.where(g.data < 0, -1, np.where(g.data <= 25, 0,
                                                 np.where(g.data >= 65, 100, -1)))
    assert np.array_equal(back.data, expected)
    assert back.resolution == pytest.approx(0.05)
    assert back.origin == (-1.0, -2.5, 0.0)


def test_big_map_round_trip(tmp_path):
    rng = np.random.default_rng(0)
    data = rng.choice(np.array([-1, 0, 100], np.int8), size=(300, 280))
    _, yml = save_map(str(tmp_path), 'big', MapData(data, 0.05, (-0.5, -0.5, 0.0)))
    assert np.array_equal(load_map(yml).data, data)


def test_rewrite_replaces_and_failed_write_keeps_the_old_map(tmp_path, monkeypatch):
    save_map(str(tmp_path), 'map', sample_grid())
    old = open(tmp_path / 'map.pgm', 'rb').read()
    new = MapData(np.zeros((2, 3), np.int8), 0.1, (0.0, 0.0, 0.0))

    def broken(src, dst):
        raise OSError(28, 'No space left on device')
    monkeypatch.setattr(map_io.os, 'replace', broken)
    with pytest.raises(OSError):
        save_map(str(tmp_path), 'map', new)
    assert open(tmp_path / 'map.pgm', 'rb').read() == old
    assert sorted(os.listdir(tmp_path)) == ['map.pgm', 'map.yaml']
    monkeypatch.undo()
    save_map(str(tmp_path), 'map', new)
    assert load_map(str(tmp_path / 'map.yaml')).data.shape == (2, 3)


def test_unwritable_folder_falls_back(tmp_path):
    blocker = tmp_path / 'a_file'
    blocker.write_text('not a folder')
    bad = str(blocker / 'maps')                  # cannot be created, even as root
    with pytest.raises(OSError):
        save_map(bad, 'map', sample_grid())
    path, errors = save_map_with_fallback([bad, str(tmp_path / 'ros_home')], 'map', sample_grid())
    assert path == str(tmp_path / 'ros_home' / 'map.yaml')
    assert len(errors) == 1 and bad in errors[0]
    assert load_map(path).data.shape == (4, 5)
    assert save_map_with_fallback([bad], 'map', sample_grid())[0] is None


def test_bad_input_is_refused(tmp_path):
    with pytest.raises(ValueError):
        save_map(str(tmp_path), 'map', MapData(np.zeros((0, 0), np.int8), 0.05, (0, 0, 0)))
    with pytest.raises(ValueError):
        save_map(str(tmp_path), 'map', MapData(np.zeros((2, 2), np.int8), float('nan'), (0, 0, 0)))


def test_loader_rejects_broken_files(tmp_path):
    (tmp_path / 'x.yaml').write_text('image: x.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n')
    (tmp_path / 'x.pgm').write_bytes(b'P2\n2 2\n255\n0 0 0 0\n')
    with pytest.raises(MapFileError, match='P5'):
        load_map(str(tmp_path / 'x.yaml'))
    (tmp_path / 'x.pgm').write_bytes(b'P5\n4 4\n255\n\x00\x00')
    with pytest.raises(MapFileError, match='bytes'):
        load_map(str(tmp_path / 'x.yaml'))
    (tmp_path / 'y.yaml').write_text('resolution: 0.05\n')
    with pytest.raises(MapFileError, match='image'):
        load_map(str(tmp_path / 'y.yaml'))
    with pytest.raises(MapFileError):
        load_map(str(tmp_path / 'missing.yaml'))
