"""The simulator's lockstep (sim/lockstep.py), the one rate limiter (common/rates.py)
and the sim_bridge parameters: without a ROS master."""
import struct
import threading

import pytest

from progetto_esame.common.params import ParamError, fill_params
from progetto_esame.common.rates import RateLimiter, period_ns
from progetto_esame.sim.lockstep import Lockstep, Pacer, SyncSpec, parse_sync_topics, stamp_from_raw

MS = 1000000


# ------------------------------------------------------------------ rates
def test_rate_limiter_fires_on_the_first_stamp_of_each_slot():
    r = RateLimiter.from_hz(40.0)
    fired = [t for t in range(1, 101) if r.due(t * MS)]
    assert fired == [1, 25, 50, 75, 100]


def test_rate_limiter_at_a_period_that_is_not_a_whole_number_of_steps():
    r = RateLimiter.from_hz(30.0)           # 33.33 ms: slot k on the first stamp >= k T
    fired = [t for t in range(1, 201) if r.due(t * MS)]
    assert fired == [1, 34, 67, 100, 134, 167, 200]


def test_rate_limiter_skips_missed_slots_and_restarts_after_a_reset():
    r = RateLimiter(10 * MS)
    assert r.due(5 * MS) and not r.due(9 * MS)
    assert r.due(95 * MS)                   # a pause: one firing, no catching up
    assert not r.due(99 * MS)
    assert r.due(3 * MS)                    # clock reset: back in slot 0 fires again


def test_rate_zero_means_never_or_every_as_asked():
    assert period_ns(0.0) is None and period_ns(-1.0) is None and period_ns(float('nan')) is None
    assert period_ns(0.0, zero='every') == 0
    every = RateLimiter.from_hz(0.0, zero='every')
    assert all(every.due(t) for t in (1, 1, 2)) and every.rate_hz == float('inf')
    never = RateLimiter.from_hz(0.0)
    assert not any(never.due(t * MS) for t in range(100)) and never.rate_hz == 0.0
    with pytest.raises(ValueError):
        period_ns(1.0, zero='sometimes')


# --------------------------------------------------------------- the param
def test_sync_topics_param_takes_names_and_full_entries():
    assert parse_sync_topics([], 0.02) == []
    out = parse_sync_topics(['my_robot/odom',
                             {'topic': '/control/lockstep', 'input': 'joint_states', 'period': 0.01},
                             {'topic': 'planner/force', 'input': 'scan', 'kind': 'header',
                              'optional': True}], 0.02)
    assert out == [SyncSpec('my_robot/odom', 'step', 0.0, 0.02, 'header'),
                   SyncSpec('/control/lockstep', 'joint_states', 0.01, 0.0, 'time'),
                   SyncSpec('planner/force', 'scan', 0.0, 0.0, 'header', True)]
    assert parse_sync_topics([{'topic': '/a/lockstep', 'input': 'scan', 'max_lag': 0}], 0.02)[0] \
        .max_lag == 0.0


@pytest.mark.parametrize('bad', ['my_robot/odom', [3], [''], [{'max_lag': 0.1}],
                                 [{'topic': 'a', 'max_lag': 'x'}], [{'topic': 'a', 'max_lag': 0}],
                                 [{'topic': 'a', 'max_lag': float('nan')}],
                                 [{'topic': 'a', 'lag': 0.1}], [{'topic': 'a', 'max_lag': True}],
                                 [{'topic': 'a', 'input': 'laser'}], [{'topic': 'a', 'kind': 'x'}],
                                 [{'topic': 'a', 'input': 'scan', 'period': -1}],
                                 [{'topic': 'a', 'optional': 'yes'}]])
def test_sync_topics_param_refuses_what_it_cannot_use(bad):
    with pytest.raises(ValueError, match='sync_topics'):
        parse_sync_topics(bad, 0.02)


def test_stamps_are_read_from_the_raw_bytes():
    time_msg = struct.pack('<II', 12, 500)
    header_msg = struct.pack('<III', 7, 3, 250000000) + b'\x04\x00\x00\x00odom'
    assert stamp_from_raw(time_msg, 'time') == 12 * 10 ** 9 + 500
    assert stamp_from_raw(header_msg, 'header') == 3 * 10 ** 9 + 250000000
    assert stamp_from_raw(b'\x00' * 7, 'time') is None


def test_bridge_params_defaults_validate_and_refuse_bad_values():
    from progetto_esame.sim.params import SimBridgeParams
    p = fill_params(SimBridgeParams, lambda name: {'sync_topics': ['a/lockstep']}.get(
        name, __import__('progetto_esame.common.params', fromlist=['MISSING']).MISSING))
    assert p.dt == 0.001 and p.laser_rate == 40.0 and p.sync == [
        SyncSpec('a/lockstep', 'step', 0.0, 0.02, 'time')]
    assert p.sim_config().camera_width == 1280
    for name, value in (('dt', 0.0), ('renderer', 'vulkan'), ('laser_rate', -1.0),
                        ('sync_topics', 'x'), ('startup_subscribers', {'scan': -1})):
        with pytest.raises(ParamError, match=name.split('_')[0]):
            fill_params(SimBridgeParams, lambda n, name=name, value=value: value if n == name
                        else __import__('progetto_esame.common.params',
                                        fromlist=['MISSING']).MISSING)


# ---------------------------------------------------------------- lockstep
class FakeClock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def make(specs, **kw):
    logs = []
    conns = kw.pop('conns', None)
    lock = Lockstep(specs, 0.001, log=logs.append,
                    connections=(lambda i: conns[i]) if conns is not None else None, **kw)
    return lock, logs


def test_a_node_is_waited_for_only_once_its_input_is_published():
    lock, _ = make([SyncSpec('/planner/lockstep', 'scan')])
    assert lock.wait(1 * MS)                       # no scan yet: nothing to wait for
    lock.published('scan', 25 * MS)
    assert [e.spec.topic for e in lock._late(25 * MS)] == ['/planner/lockstep']
    lock.answer(0, 25 * MS)
    assert lock._late(25 * MS) == [] and lock.wait(26 * MS)
    assert lock.entries[0].waits == 0


def test_max_lag_lets_the_simulation_run_that_far_past_the_input():
    lock, _ = make([SyncSpec('/qr/lockstep', 'image', max_lag=0.05)])
    lock.published('image', 100 * MS)
    assert lock._late(149 * MS) == []
    assert len(lock._late(150 * MS)) == 1
    lock.answer(0, 100 * MS)
    assert lock._late(150 * MS) == []


def test_period_picks_the_inputs_the_node_answers():
    # the control answers the odometry, published on the first reading of each 10 ms
    lock, _ = make([SyncSpec('/control/lockstep', 'joint_states', period=0.01)])
    for t in range(1, 13):
        lock.published('joint_states', t * MS)
    assert lock.entries[0].required(12 * MS) == 10 * MS
    lock.answer(0, 1 * MS)
    assert len(lock._late(12 * MS)) == 1
    lock.answer(0, 10 * MS)
    assert lock._late(12 * MS) == []


def test_step_input_holds_a_stamped_topic_within_max_lag():
    lock, _ = make([SyncSpec('my_robot/odom', 'step', max_lag=0.02, kind='header')])
    lock.answer(0, 5 * MS)
    assert lock._late(25 * MS) == [] and len(lock._late(26 * MS)) == 1


def test_wait_returns_when_the_answer_comes_from_another_thread():
    lock, _ = make([SyncSpec('/planner/lockstep', 'scan')], timeout_s=30.0)
    lock.published('scan', 25 * MS)
    t = threading.Timer(0.05, lock.answer, args=(0, 25 * MS))
    t.start()
    assert lock.wait(25 * MS, slice_s=5.0)          # woken by the answer, not the slice
    t.join()
    e = lock.entries[0]
    assert e.waits == 1 and not e.dropped and 0.0 < e.waited_s < 5.0


def test_a_silent_node_is_dropped_once_after_the_timeout_then_taken_back():
    clock = FakeClock()
    lock, logs = make([SyncSpec('/slam_gmapping/lockstep', 'scan')], timeout_s=1.0,
                      conns=[1], clock=clock)
    lock.answer(0, 0)
    lock.published('scan', 25 * MS)

    def shutdown():
        clock.t += 0.3                             # each wait slice: 0.3 s of wall time
        return False
    assert lock.wait(25 * MS, shutdown, slice_s=0.001)
    assert lock.entries[0].dropped and len(logs) == 1 and 'no answer' in logs[0]
    lock.published('scan', 50 * MS)
    assert lock.wait(50 * MS, shutdown, slice_s=0.001) and len(logs) == 1   # not waited for
    lock.answer(0, 50 * MS)
    assert not lock.entries[0].dropped and 'again' in logs[1]


def test_a_first_answer_gets_the_longer_first_timeout():
    # slam_gmapping's first scan took 5.1 s wall beside a hog: dropped there, the
    # simulation ran 50 ms on without it and the run was no longer the same
    clock = FakeClock()
    lock, logs = make([SyncSpec('/slam_gmapping/lockstep', 'scan')], timeout_s=1.0,
                      conns=[1], clock=clock, first_timeout_s=10.0)
    lock.published('scan', 1 * MS)
    waited = []

    def shutdown():
        clock.t += 0.5
        waited.append(clock.t)
        if len(waited) == 6:                       # 3 s: past timeout_s, not first_timeout_s
            lock.answer(0, 1 * MS)
        return False
    assert lock.wait(2 * MS, shutdown, slice_s=0.001)
    assert not lock.entries[0].dropped and logs == []
    lock.published('scan', 26 * MS)                # answered once: now timeout_s
    assert lock.wait(27 * MS, shutdown, slice_s=0.001)
    assert lock.entries[0].dropped and 'no answer' in logs[0]


def test_a_node_whose_publisher_is_gone_is_dropped_at_once():
    conns = [1]
    lock, logs = make([SyncSpec('/opencv/lockstep', 'image')], timeout_s=100.0, conns=conns)
    lock.answer(0, 0)
    lock.published('image', 500 * MS)
    conns[0] = 0
    assert lock.wait(600 * MS, slice_s=0.001)
    assert lock.entries[0].dropped and 'no publisher' in logs[0]


def test_shutdown_ends_the_wait():
    lock, _ = make([SyncSpec('/planner/lockstep', 'scan')], timeout_s=100.0)
    lock.published('scan', 25 * MS)
    assert not lock.wait(25 * MS, lambda: True)


def test_startup_waits_for_the_publishers_and_drops_the_optional_missing_ones():
    clock = FakeClock()
    asked = []

    def connections(i):
        asked.append(i)
        return 1 if i == 0 and len(asked) > 6 else 0     # the control comes up later
    specs = [SyncSpec('/control/lockstep', 'joint_states'),
             SyncSpec('/planner/force', 'scan', kind='header', optional=True)]
    logs = []
    lock = Lockstep(specs, 0.001, log=logs.append, connections=connections, clock=clock)
    assert lock.wait_for_publishers(10.0, extra=lambda: True)
    assert not lock.entries[0].dropped and lock.entries[1].dropped
    assert logs == ['lockstep: /planner/force has no publisher at the start: not waited for '
                    'any more (the simulation goes on without it)']


def test_startup_gives_up_after_its_timeout():
    clock = FakeClock()
    logs = []

    def connections(i):
        clock.t += 1.0
        return 0
    lock = Lockstep([SyncSpec('/control/lockstep', 'joint_states')], 0.001, log=logs.append,
                    connections=connections, clock=clock)
    assert not lock.wait_for_publishers(3.0)
    assert 'still no publisher on /control/lockstep' in logs[0] and lock.entries[0].dropped


def test_pacer_sleeps_to_the_real_time_factor_and_never_rushes():
    p = Pacer(2.0)
    assert p.sleep_for(0.0, 100.0) == 0.0            # first call anchors
    assert p.sleep_for(1.0, 100.0) == pytest.approx(0.5)
    assert p.sleep_for(1.0, 100.499) == 0.0          # within min_sleep
    assert p.sleep_for(2.0, 103.0) == 0.0            # 2 s behind: starts over from here
    assert p.sleep_for(3.0, 103.0) == pytest.approx(0.5)
    assert Pacer(0.0).sleep_for(5.0, 0.0) == 0.0


def test_startup_grace_waits_a_little_for_the_optional_ones():
    clock = FakeClock()
    asked = []

    def connections(i):
        asked.append(i)
        clock.t += 0.1
        return 1 if i == 0 or len(asked) > 10 else 0     # the optional one comes late
    specs = [SyncSpec('/control/lockstep', 'joint_states'),
             SyncSpec('/slam_gmapping/lockstep', 'scan', optional=True)]
    lock = Lockstep(specs, 0.001, log=lambda m: None, connections=connections, clock=clock)
    assert lock.wait_for_publishers(10.0, grace_s=5.0)
    assert not any(e.dropped for e in lock.entries)
    late = Lockstep(specs, 0.001, log=lambda m: None, clock=clock,
                    connections=lambda i: (clock.__setattr__('t', clock.t + 0.1), i == 0)[1])
    assert late.wait_for_publishers(10.0, grace_s=1.0)
    assert late.entries[1].dropped and not late.entries[0].dropped


def test_command_schedule_applies_each_command_latency_after_its_stamp():
    from progetto_esame.sim.lockstep import CommandSchedule
    c = CommandSchedule(0.01)
    c.push(10 * MS, 'a')
    c.push(20 * MS, 'b')
    assert c.due(19 * MS) is None
    assert c.due(20 * MS) == 'a'
    assert c.due(29 * MS) is None
    assert c.due(45 * MS) == 'b'                   # late: applied at once, the newest
    now = CommandSchedule(0.0)
    now.push(10 * MS, 'x')
    now.push(10 * MS, 'y')
    assert now.due(10 * MS) == 'y' and now.due(11 * MS) is None
