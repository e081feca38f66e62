"""The simulator's side of the lockstep: hold the physics until the nodes have answered.

Every node whose output feeds back into the simulation (odometry, control, planner,
SLAM, the QR node) publishes on ``~lockstep`` (std_msgs/Time) the sim stamp of the
newest input it has completely answered, after publishing its outputs for it
(``progetto_esame.nodes.common.LockstepAnswer``). The bridge, after publishing an
input at stamp ``s`` (a scan, an image, the joint states of an odometry slot), does
not step past ``s + max_lag`` before each node that answers that input has answered
``s``. With ``max_lag`` 0 the answer is in before the next physics step, so what the
nodes do no longer depends on how much CPU they got: same seed, same run.

A node that disappears (its publisher gone, or no answer for ``timeout`` wall
seconds while the bridge waits for it) is reported once and then not waited for,
so the simulation never hangs; a later answer takes it back in. The waiting is a
condition variable woken by the answers, not a polling loop.

Pure Python (no rospy): the node adapter feeds it answers and connection counts.
"""
import collections
import dataclasses
import math
import struct
import threading
import time
from typing import Callable, Dict, List, Optional, Sequence

from progetto_esame.common.rates import RateLimiter

__all__ = ['INPUTS', 'SyncSpec', 'parse_sync_topics', 'stamp_from_raw', 'Lockstep', 'Pacer',
           'CommandSchedule']

#: what a waited-for node may answer: a bridge output, or ``step`` (every physics
#: step: a header-stamped topic held to ``max_lag`` behind the simulation)
INPUTS = ('step', 'joint_states', 'scan', 'image')

_NS = 1000000000


@dataclasses.dataclass
class SyncSpec:
    """One node the bridge waits for.

    ``topic``: its answer topic; ``input``: the bridge output it answers (one of
    :data:`INPUTS`); ``period`` (s): it answers only the first input of each period
    slot (the odometry publishes its 1 kHz integration at 100 Hz; 0 = every input);
    ``max_lag`` (s of sim time): how far the bridge may step past an input before
    the answer must be in; ``kind``: ``time`` (std_msgs/Time, the protocol) or
    ``header`` (any message starting with a std_msgs/Header, e.g. the odometry);
    ``optional``: the start does not wait for its publisher (a fallback topic).
    """
    topic: str
    input: str = 'step'
    period: float = 0.0
    max_lag: float = 0.0
    kind: str = 'time'
    optional: bool = False


def _positive_or_zero(name: str, topic: str, v) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
        raise ValueError('~sync_topics %s: %s %r is not a number of seconds >= 0'
                         % (topic, name, v))
    return float(v)


def parse_sync_topics(entries, default_lag: float) -> List[SyncSpec]:
    """The ``~sync_topics`` param as a list of :class:`SyncSpec`.

    Each entry is a topic name (a header-stamped topic held to ``default_lag`` s
    behind the simulation, the old form) or a dict with ``topic`` and optionally
    ``input``, ``period``, ``max_lag`` (default 0 for an input: answered before the
    next step; ``default_lag`` for ``step``), ``kind`` (a name ending in
    ``lockstep`` is of kind ``time``), ``optional``. ValueError says what is wrong.
    """
    if not isinstance(entries, (list, tuple)):
        raise ValueError('~sync_topics must be a list, got %r' % (entries,))
    out = []
    for e in entries:
        if isinstance(e, str) and e:
            e = {'topic': e}
        if not (isinstance(e, dict) and isinstance(e.get('topic'), str) and e['topic']
                and set(e) <= {'topic', 'input', 'period', 'max_lag', 'kind', 'optional'}):
            raise ValueError('~sync_topics entry %r is neither a topic name nor '
                             '{topic: NAME, input: ..., period: S, max_lag: S, kind: ...}'
                             % (e,))
        topic = e['topic']
        inp = e.get('input', 'step')
        if inp not in INPUTS:
            raise ValueError('~sync_topics %s: input %r is not one of %s'
                             % (topic, inp, ', '.join(INPUTS)))
        kind = e.get('kind', 'time' if topic.rstrip('/').endswith('lockstep') else 'header')
        if kind not in ('time', 'header'):
            raise ValueError('~sync_topics %s: kind %r is not time or header' % (topic, kind))
        # an input answered: at once by default (strict lockstep); a step: default_lag
        lag = _positive_or_zero('max_lag', topic,
                                e.get('max_lag', default_lag if inp == 'step' else 0.0))
        if inp == 'step' and lag <= 0:
            raise ValueError('~sync_topics %s: max_lag must be > 0 s for input step '
                             '(a topic cannot answer a step before it is taken)' % topic)
        optional = e.get('optional', False)
        if not isinstance(optional, bool):
            raise ValueError('~sync_topics %s: optional %r is not true or false'
                             % (topic, optional))
        out.append(SyncSpec(topic, inp, _positive_or_zero('period', topic, e.get('period', 0.0)),
                            lag, kind, optional))
    return out


def stamp_from_raw(buf: bytes, kind: str) -> Optional[int]:
    """The stamp (ns) of a serialised std_msgs/Time (``kind`` time) or of a message
    whose first field is a std_msgs/Header (``header``), without deserialising it;
    None when the buffer is too short."""
    off = 0 if kind == 'time' else 4
    if len(buf) < off + 8:
        return None
    secs, nsecs = struct.unpack_from('<II', buf, off)
    return secs * _NS + nsecs


class _Entry:
    """What the lockstep knows of one waited-for node."""

    def __init__(self, spec: SyncSpec) -> None:
        self.spec = spec
        self.lag_ns = int(round(spec.max_lag * 1e9))
        self.every = RateLimiter(int(round(spec.period * 1e9)) if spec.period > 0 else 0)
        self.is_step = spec.input == 'step'
        self.pending = collections.deque()   # input stamps (ns) not known answered yet
        self.answered = -1                   # ns: newest stamp answered
        self.answer_wall: Optional[float] = None
        self.dropped = False                 # reported gone: not waited for
        self.ever_connected = False
        self.waits = 0                       # steps held for it
        self.waited_s = 0.0                  # wall seconds held for it

    def note_input(self, stamp_ns: int) -> None:
        if self.every.due(stamp_ns):
            self.pending.append(stamp_ns)

    def required(self, t_ns: int) -> int:
        """The newest input stamp (ns) that must be answered at sim time ``t_ns``; -1: none."""
        if self.spec.input == 'step':
            return t_ns - self.lag_ns
        limit = t_ns - self.lag_ns
        need = -1
        pend = self.pending
        while pend and pend[0] <= self.answered:
            pend.popleft()
        for s in pend:
            if s > limit:
                break
            need = s
        return need


class Lockstep:
    """Holds the simulation until every waited-for node has answered what it must.

    The bridge calls :meth:`published` for each input it publishes, :meth:`wait`
    once per physics step; the answer callbacks call :meth:`answer`. ``connections``
    gives, per entry index, how many publishers the answer topic has (None: unknown);
    ``log`` receives one warning or info line per change of a node's state.
    """

    def __init__(self, specs: Sequence[SyncSpec], step_s: float, timeout_s: float = 5.0,
                 connections: Optional[Callable[[int], Optional[int]]] = None,
                 log: Callable[[str], None] = print,
                 clock: Callable[[], float] = time.monotonic,
                 first_timeout_s: Optional[float] = None) -> None:
        self.step_ns = int(round(step_s * 1e9))
        self.entries = [_Entry(s) for s in specs]
        self.timeout = float(timeout_s)
        # a node's first answer may take much longer (imports, first-call setup on a
        # loaded machine): it gets this long before it is reported gone
        self.first_timeout = float(first_timeout_s if first_timeout_s is not None
                                   else timeout_s)
        self.connections = connections or (lambda i: None)
        self.log = log
        self.clock = clock
        self.cond = threading.Condition()
        self._by_input: Dict[str, List[_Entry]] = {k: [] for k in INPUTS}
        for e in self.entries:
            self._by_input[e.spec.input].append(e)

    # ------------------------------------------------------------ inputs/answers
    def published(self, input_name: str, stamp_ns: int) -> None:
        """The bridge published ``input_name`` stamped ``stamp_ns``."""
        for e in self._by_input[input_name]:
            e.note_input(stamp_ns)

    def answer(self, index: int, stamp_ns: Optional[int]) -> None:
        """Entry ``index`` answered up to ``stamp_ns`` (from its topic's callback)."""
        if stamp_ns is None:
            return
        e = self.entries[index]
        with self.cond:
            e.ever_connected = True
            if stamp_ns > e.answered:
                e.answered = stamp_ns
            e.answer_wall = self.clock()
            if e.dropped:
                e.dropped = False
                self.log('lockstep: %s answers again (%.3f s): waited for again'
                         % (e.spec.topic, stamp_ns * 1e-9))
            self.cond.notify_all()

    # ------------------------------------------------------------------ waiting
    def _late(self, t_ns: int) -> List[_Entry]:
        """The entries that have not answered what they must by ``t_ns`` (called every
        physics step: the common case, nothing pending, costs a few attribute reads)."""
        late = []
        for e in self.entries:
            if e.dropped:
                continue
            if e.is_step:
                if e.answered < t_ns - e.lag_ns:
                    late.append(e)
                continue
            pend = e.pending
            if not pend:
                continue
            answered = e.answered
            while pend and pend[0] <= answered:
                pend.popleft()
            if pend and pend[0] <= t_ns - e.lag_ns:
                late.append(e)
        return late

    def _drop(self, e: _Entry, why: str) -> None:
        e.dropped = True
        self.log('lockstep: %s %s: not waited for any more (the simulation goes on '
                 'without it)' % (e.spec.topic, why))

    def wait(self, t_ns: int, is_shutdown: Callable[[], bool] = lambda: False,
             slice_s: float = 0.2) -> bool:
        """Blocks until no entry is late at sim time ``t_ns`` (True), or shutdown
        (False). An entry whose publisher is gone, or that gave no answer for
        ``timeout`` s while waited for, is dropped (one log line)."""
        late = self._late(t_ns)
        if not late:
            return True
        start = self.clock()
        held = list(late)
        for e in held:
            e.waits += 1
        try:
            with self.cond:
                while late:
                    if is_shutdown():
                        return False
                    self.cond.wait(slice_s)
                    now = self.clock()
                    for e in self._late(t_ns):
                        n = self.connections(self.entries.index(e))
                        if n == 0 and e.ever_connected:
                            self._drop(e, 'has no publisher any more')
                        elif now - max(start, e.answer_wall or start) > (
                                self.timeout if e.answer_wall is not None
                                else self.first_timeout):
                            self._drop(e, 'gave no answer for %.1f s of wall time (waiting '
                                       'for its answer to %.3f s)'
                                       % (now - max(start, e.answer_wall or start),
                                          e.required(t_ns) * 1e-9))
                    late = self._late(t_ns)
        finally:
            waited = self.clock() - start
            for e in held:
                e.waited_s += waited
        return True

    def wait_for_publishers(self, timeout_s: float, is_shutdown: Callable[[], bool]
                            = lambda: False, extra: Callable[[], bool] = lambda: True,
                            grace_s: float = 0.0) -> bool:
        """At start: blocks until every non-optional entry's topic has a publisher and
        ``extra()`` is true (the bridge: its inputs have their subscribers), at most
        ``timeout_s`` wall seconds, then at most ``grace_s`` more for the optional
        ones; True when the non-optional ones are there. An entry with no publisher
        then is dropped at once (logged; a later answer takes it back in)."""
        end = self.clock() + timeout_s
        ok = False
        grace_end = None
        while not is_shutdown():
            for i, e in enumerate(self.entries):
                if self.connections(i):
                    e.ever_connected = True
            missing = [e for e in self.entries if not e.ever_connected and not e.spec.optional]
            ok = not missing and extra()
            if ok:
                grace_end = self.clock() + grace_s if grace_end is None else grace_end
                if all(e.ever_connected for e in self.entries) or self.clock() >= grace_end:
                    break
            elif self.clock() >= end:
                break
            with self.cond:
                self.cond.wait(0.05)
        if not ok and not is_shutdown():
            self.log('lockstep: after %.0f s still no publisher on %s%s: starting anyway'
                     % (timeout_s, ', '.join(e.spec.topic for e in missing) or 'none',
                        '' if extra() else ' (and some inputs have no subscriber yet)'))
        for e in self.entries:
            if not e.ever_connected:
                self._drop(e, 'has no publisher at the start')
        return ok

    def summary(self) -> str:
        """'topic N times' per entry: how often each held the simulation."""
        return ', '.join('%s %d times %.1f s%s' % (e.spec.topic, e.waits, e.waited_s,
                                                 ' (dropped)' if e.dropped else '')
                         for e in self.entries)


class Pacer:
    """Real-time pacing: how long to sleep so that sim time runs at ``rtf`` x wall time
    (0 = as fast as possible). After falling more than ``max_behind_s`` behind (a
    slow frame, a held lockstep) it starts over instead of rushing to catch up."""

    def __init__(self, rtf: float, max_behind_s: float = 1.0, min_sleep_s: float = 0.002) -> None:
        self.rtf = float(rtf)
        self.max_behind = max_behind_s
        self.min_sleep = min_sleep_s
        self.wall0: Optional[float] = None
        self.sim0 = 0.0

    def sleep_for(self, sim_s: float, wall_s: float) -> float:
        """Seconds to sleep now (0 when none is due) at sim time ``sim_s``, wall ``wall_s``."""
        if self.rtf <= 0:
            return 0.0
        if self.wall0 is None:
            self.wall0, self.sim0 = wall_s, sim_s
            return 0.0
        ahead = self.wall0 + (sim_s - self.sim0) / self.rtf - wall_s
        if ahead > self.min_sleep:
            return ahead
        if ahead < -self.max_behind:
            self.wall0, self.sim0 = wall_s, sim_s
        return 0.0


class CommandSchedule:
    """Stamped wheel commands applied ``latency`` of sim time after their stamp.

    With a latency the simulation need not wait for the control's answer right after
    the odometry step: it runs on (the control computes meanwhile) and holds only if
    the command is not in when it is due, and the command takes effect at the same
    sim instant on any machine. Latency 0: due at once (the strict lockstep).
    """

    def __init__(self, latency_s: float) -> None:
        self.latency_ns = int(round(latency_s * 1e9))
        self._queue = collections.deque()
        self._lock = threading.Lock()

    def push(self, stamp_ns: int, command) -> None:
        """A command answering the odometry step stamped ``stamp_ns`` (any thread)."""
        with self._lock:
            self._queue.append((stamp_ns + self.latency_ns, command))

    def due(self, t_ns: int):
        """The newest command due at sim time ``t_ns`` (None: none new)."""
        out = None
        with self._lock:
            q = self._queue
            while q and q[0][0] <= t_ns:
                out = q.popleft()[1]
        return out
