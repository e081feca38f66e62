"""slam_gmapping node support: the scan queue (tf message filter), the node's
parameters (one dataclass, slashes stripped), the replay's parameter sources."""
import threading

import pytest

from progetto_esame.common.params import MISSING, ParamError, fill_params
from progetto_esame.slam.node_params import SlamNodeParams, strip_slash
from progetto_esame.slam.scan_queue import ScanQueue


def test_queue_keeps_order_and_counts_what_it_drops():
    q = ScanQueue(3)
    assert all(q.put(i) for i in range(3))
    assert q.full()
    assert not q.put(3)                         # full: the oldest (0) goes
    assert (q.dropped, q.put_count, len(q)) == (1, 4, 3)
    assert [q.get(0.0) for _ in range(3)] == [1, 2, 3]
    assert q.get(0.0) is None


def test_queue_get_waits_for_a_put_and_close_ends_every_wait():
    q = ScanQueue(2)
    got = []
    t = threading.Thread(target=lambda: got.append(q.get(10.0)))
    t.start()
    q.put('scan')
    t.join(5.0)
    assert got == ['scan']
    t = threading.Thread(target=lambda: got.append(q.get(10.0)))
    t.start()
    q.close()
    t.join(5.0)
    assert not t.is_alive() and got[-1] is None and q.closed
    q.wait_event(10.0)                          # returns at once once closed


def test_queue_size_must_be_positive():
    with pytest.raises(ValueError):
        ScanQueue(0)


def lookup(values):
    return lambda name: values.get(name, MISSING)


def test_node_params_defaults_strip_slashes_and_name_bad_values():
    p = fill_params(SlamNodeParams, lookup({}))
    assert (p.base_frame, p.odom_frame, p.map_frame) == ('base_link', 'odom', 'map')
    assert (p.map_update_interval, p.transform_publish_period) == (5.0, 0.05)
    assert p.particles == 30 and not p.clear_no_return
    p = fill_params(SlamNodeParams, lookup({'base_frame': '/base_footprint',
                                             'odom_frame': '/odom'}))
    assert (p.base_frame, p.odom_frame) == ('base_footprint', 'odom')
    assert strip_slash('/camera_depth_frame') == 'camera_depth_frame'
    for bad in ({'scan_queue': 0}, {'map_frame': '/'}, {'tf_timeout': -1.0},
                {'particles': 0}, {'map_update_interval': float('nan')}):
        with pytest.raises(ParamError) as e:
            fill_params(SlamNodeParams, lookup(bad))
        assert list(bad)[0] in str(e.value)


def test_replay_reads_a_yaml_when_no_master(tmp_path):
    from progetto_esame.nodes.slam_gmapping_replay import load_params
    f = tmp_path / 'p.yaml'
    f.write_text('particles: 80\nsrt: 0.02\nbase_frame: /base_footprint\n')
    p, source = load_params(str(f), use_master=False)
    assert (p.particles, p.srt, p.base_frame, source) == (80, 0.02, 'base_footprint', str(f))
    p, source = load_params(None, use_master=False)
    assert p.particles == 30 and source == 'defaults'


def test_replay_refuses_an_unknown_loop_layout(capsys):
    pytest.importorskip('rospy')
    from progetto_esame.nodes.slam_gmapping_replay import main
    with pytest.raises(SystemExit) as e:
        main(['--bag_filename', 'none.bag', '--close_loops', '--loop_layout', 'filter'])
    assert e.value.code == 2
    assert "invalid choice: 'filter'" in capsys.readouterr().err


def test_replay_weighs_the_odometry_by_the_loops_unless_told_not_to():
    from progetto_esame.nodes.slam_gmapping_replay import loop_closure_params, parser
    from progetto_esame.slam.posegraph import LoopClosureParams
    base = ['--bag_filename', 'b.bag', '--close_loops']
    lp = loop_closure_params(parser().parse_args(base))
    assert lp.odometry_from_loops and lp.layout == 'estimate'
    assert lp.odometry_calibration == LoopClosureParams.odometry_calibration
    lp = loop_closure_params(parser().parse_args(base + ['--no_odometry_from_loops',
                                                         '--loop_layout', 'fused']))
    assert not lp.odometry_from_loops and lp.layout == 'fused'
    for mode in ('filter', 'loops', 'solution'):
        lp = loop_closure_params(parser().parse_args(base + ['--odometry_calibration', mode]))
        assert lp.odometry_from_loops and lp.odometry_calibration == mode
    assert lp.loop_noise == LoopClosureParams.loop_noise == 'walk'
    for mode in ('scale', 'ml'):
        lp = loop_closure_params(parser().parse_args(base + ['--loop_noise', mode]))
        assert lp.loop_noise == mode and lp.odometry_calibration == 'filter'
    assert lp.check_calibration and LoopClosureParams.check_calibration
    lp = loop_closure_params(parser().parse_args(base + ['--no_check_calibration']))
    assert not lp.check_calibration and lp.odometry_from_loops
    assert lp.rematch and LoopClosureParams.rematch
    lp = loop_closure_params(parser().parse_args(base + ['--no_rematch']))
    assert not lp.rematch and lp.check_calibration
    lp = loop_closure_params(parser().parse_args(base + ['--rematch']))
    assert lp.rematch and lp.check_calibration
    assert lp.rematch_odometry == LoopClosureParams.rematch_odometry
    for flag, on in (('--rematch_odometry', True), ('--no_rematch_odometry', False)):
        lp = loop_closure_params(parser().parse_args(base + [flag]))
        assert lp.rematch_odometry == on and lp.rematch
    assert lp.filter_from_loops and LoopClosureParams.filter_from_loops
    lp = loop_closure_params(parser().parse_args(base + ['--no_filter_from_loops']))
    assert not lp.filter_from_loops and lp.rematch_odometry == LoopClosureParams.rematch_odometry
    assert lp.scale_from_crispness and LoopClosureParams.scale_from_crispness
    lp = loop_closure_params(parser().parse_args(base + ['--no_scale_from_crispness']))
    assert not lp.scale_from_crispness and lp.filter_from_loops
    assert lp.filter_xy_floor == LoopClosureParams.filter_xy_floor == 0.2
    lp = loop_closure_params(parser().parse_args(base + ['--filter_xy_floor', '1']))
    assert lp.filter_xy_floor == 1.0 and lp.scale_from_crispness
    with pytest.raises(ValueError, match='filter_xy_floor'):
        loop_closure_params(parser().parse_args(base + ['--filter_xy_floor', '0']))
