"""The planner's fixed latency on the SLAM's maps (planning/slam_input.py)."""
from progetto_esame.planning.slam_input import pending_due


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
