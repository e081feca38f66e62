"""The consumers' side of the lockstep (sim/stamped.py): an input used by its stamp,
and known to be in before it is used."""
import threading

from progetto_esame.sim.stamped import StampedStream

MS = 1000000  # ns


def test_complete_only_once_the_item_at_or_after_the_stamp_or_a_period_says_so():
    s = StampedStream()
    assert not s.complete_at(0)                       # nothing yet: unknown
    s.add(0, 'a')
    assert s.complete_at(0) and not s.complete_at(1)  # no period known yet
    s.add(25 * MS, 'b')
    assert s.period() == 25 * MS
    assert s.complete_at(49 * MS)                     # the next is due at 50 ms
    assert not s.complete_at(50 * MS)
    assert not s.complete_at(50 * MS + 1)
    assert s.complete_at(49 * MS, use_period=False) is False
    assert s.at(49 * MS) == (25 * MS, 'b') and s.at(24 * MS) == (0, 'a')
    assert s.at(-1) is None


def test_a_stamp_going_back_starts_the_stream_over():
    s = StampedStream()
    for k in range(3):
        s.add(k * 10 * MS, k)
    s.add(5 * MS, 'restart')
    assert s.items == [(5 * MS, 'restart')] and s.period() is None


def test_wait_returns_when_the_completing_item_comes_from_another_thread():
    s = StampedStream()
    s.add(0, 'a')
    s.add(25 * MS, 'b')
    t = threading.Timer(0.05, s.add, args=(50 * MS, 'c'))
    t.start()
    assert s.wait_complete(60 * MS, timeout=10.0)
    t.join()
    assert s.at(60 * MS)[1] == 'c' and not s.gone


def test_a_timed_out_wait_marks_the_stream_gone_until_its_next_item():
    s = StampedStream()
    s.add(0, 'a')
    assert not s.wait_complete(10 * MS, timeout=0.01)
    assert s.gone
    assert not s.wait_complete(10 * MS, timeout=10.0)   # at once while gone
    s.add(10 * MS, 'b')
    assert not s.gone and s.wait_complete(10 * MS, timeout=0.01)


def test_stop_ends_a_wait_without_marking_the_stream_gone():
    s = StampedStream()
    assert not s.wait_complete(0, timeout=10.0, stop=lambda: True)
    assert not s.gone


def test_take_until_returns_each_item_once_in_order_and_keeps_the_position():
    s = StampedStream()
    for k in range(4):                               # 2 Hz frames
        s.add(k * 500 * MS, ['id%d' % k] if k == 2 else [])
    assert [st for st, _ in s.take_until(1000 * MS)] == [0, 500 * MS, 1000 * MS]
    assert s.take_until(1000 * MS) == []
    got = s.take_until(2000 * MS)
    assert got == [(1500 * MS, [])]
    assert s.take_until(2000 * MS) == []
    assert s.complete_at(1999 * MS) and not s.complete_at(2000 * MS)   # period still known
    s.add(2000 * MS, ['id1'])
    assert s.take_until(2000 * MS) == [(2000 * MS, ['id1'])]


def test_keep_bounds_the_items():
    s = StampedStream(keep=3)
    for k in range(10):
        s.add(k, k)
    assert [st for st, _ in s.items] == [7, 8, 9]


def test_the_producers_word_on_its_next_stamp_completes_the_stream_from_the_first_item():
    s = StampedStream()
    s.add(1 * MS, 'cmd0', next_ns=25 * MS)          # the planner: scans every 25 ms
    assert s.complete_at(25 * MS) and not s.complete_at(26 * MS)
    s.add(26 * MS, 'cmd1', next_ns=25 * MS)
    assert s.complete_at(50 * MS) and s.at(50 * MS)[1] == 'cmd1'
    s.add(51 * MS, 'cmd2')                           # no word: the stamps' period again
    assert s.complete_at(75 * MS) and not s.complete_at(76 * MS)
