"""The planner's fixed latency on the SLAM's maps (planning/slam_input.py)."""
from progetto_esame.common.rates import pending_due


def test_newest_due_item_is_taken_and_older_dropped():
    pending = [(1.0, 'a'), (2.0, 'b'), (3.0, 'c')]
    assert pending_due(pending, 1.4, 0.5) is None          # 1.0 is due at 1.5
    assert pending == [(1.0, 'a'), (2.0, 'b'), (3.0, 'c')]
    assert pending_due(pending, 2.5, 0.5) == (2.0, 'b')     # a is older: dropped with it
    assert pending == [(3.0, 'c')]
    assert pending_due(pending, 3.49, 0.5) is None
    assert pending_due(pending, 3.5, 0.5) == (3.0, 'c')
    assert pending == []
    assert pending_due(pending, 10.0, 0.5) is None


def test_zero_latency_takes_everything_up_to_now():
    pending = [(0.5, 'x'), (0.4, 'y'), (0.9, 'z')]
    assert pending_due(pending, 0.5, 0.0) == (0.5, 'x')
    assert pending == [(0.9, 'z')]


def test_pose_history_gives_the_pose_at_the_scan_stamp():
    from progetto_esame.planning.slam_input import PoseHistory
    h = PoseHistory(keep=3)
    assert h.at(1.0) is None and h.newest_stamp() is None
    for t in (0.00, 0.01, 0.02, 0.03):
        h.add(t, (t, 0.0, 0.0))
    h.add(0.015, 'late and older: ignored')
    assert h.newest_stamp() == 0.03 and len(h.items) == 3
    assert h.at(0.025) == (0.02, (0.02, 0.0, 0.0))     # the newest at or before
    assert h.at(0.03)[0] == 0.03 and h.at(5.0)[0] == 0.03
    assert h.at(0.0)[0] == 0.01                          # older than kept: the oldest


def test_pose_history_knows_when_the_pose_at_a_stamp_is_final():
    from progetto_esame.planning.slam_input import PoseHistory
    h = PoseHistory()
    assert not h.complete_at(0.025)
    h.add(0.01, 'a')
    assert not h.complete_at(0.025)                      # no rate known yet
    h.add(0.02, 'b')                                     # 100 Hz: the next is at 0.03
    assert h.period() == 0.01 or abs(h.period() - 0.01) < 1e-12
    assert h.complete_at(0.025) and h.at(0.025)[1] == 'b'
    assert not h.complete_at(0.035)                      # 0.03 may still come
    h.add(0.03, 'c')
    assert h.complete_at(0.03) and h.at(0.03)[1] == 'c'
