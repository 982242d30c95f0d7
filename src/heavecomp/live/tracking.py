"""Per-stream bookkeeping: which datagrams are new, lost, duplicated, reordered or late.

A :class:`StreamTracker` is offered every decoded datagram of one stream (MRU or
winch feedback) and says whether it is the newest sample to use. Its
:class:`StreamStats` counts what it saw:

- **lost**: sequence numbers never received intact (dropped on the way or
  malformed); a gap is counted when a newer number arrives, and taken back if the
  missing datagram turns up later;
- **duplicated**: a sequence number already received;
- **reordered**: an older sequence number that had not been received, arriving
  within the lateness bound (not used: a newer sample is already in hand);
- **late**: a datagram that took longer than ``late_after`` beyond the fastest
  delivery seen recently (its age on arrival, sender clock to receiver clock, minus
  the windowed minimum of that age, which absorbs the clock offset between the two
  machines); late datagrams are not used;
- **unusable**: intact, but the sender flags the data as not valid (an MRU still
  settling, a TSS1 status other than settled);
- **malformed**, **foreign**: counted by the caller, which owns the decoding and
  the sender check (``--mru-source``/``--winch-source``);
- **resyncs**, **stray**: sequence resynchronisations, and numbers that jumped
  but were not followed (below);
- **future_stamp**: time stamps not trusted (below);
- **clock_resyncs**: re-anchorings of the delivery-delay baseline (below).

Sequence rule (a sender that reboots or jumps): with ``newest`` the newest number
received, ``elapsed`` the periods since it arrived and ``N = resync`` (default 50):

- a number 1..N ahead of ``newest``, or more than N ahead but within N of
  ``newest + elapsed`` (a gap as long as the silence), is the next sample; the
  numbers skipped are **lost**;
- any other number more than N ahead, or more than N behind (an MRU that
  rebooted to 0, a jump of +5000, a wild number) is a candidate: not used, and
  counted **stray**. If the next number follows it (1..N ahead of it), the
  sender really did restart or jump: a **resync**, the second number is taken
  as the new reference and used, the candidate is no longer counted stray, the
  numbers in between are not counted lost, and the delivery-delay baseline
  starts afresh (a restarted sender restarts its clock too). A resync thus
  costs one sample (10 ms), and a single wild number costs nothing but itself;
- a number 1..N behind is reordered (or a duplicate), and takes back a loss
  counted at its gap; ``lost`` never goes below zero and never counts numbers
  from before a resync.

Time stamp rule (the delivery delay is ``arrival - stamp``, compared with its
windowed minimum, the baseline): a delay more than ``stamp_tolerance`` (default
1 s) *shorter* than the baseline is a time stamp in the future that no network
explains: it is not trusted (the datagram is judged by its sequence number
alone, never late, and the stamp is kept out of the baseline), counted
**future_stamp**. After ``clock_resync`` (default 10) consecutive datagrams whose
delay is more than ``stamp_tolerance`` from the baseline, either way, the
sender's clock has jumped: the baseline starts afresh from them, counted
**clock_resyncs** (until then those more than a second behind stay late).

TSS1 sentences carry neither a sequence number nor a timestamp: for them, the
lost count is the number of sentences the elapsed time calls for at the nominal
rate minus the number received (re-anchored every ``block`` sentences, so that
a sender clock off by 100 ppm costs less than one sample per block and arrival
jitter does not accumulate); a byte-identical copy of the previous sentence
that arrives when more sentences than that have come is a duplicate; lateness
and reordering cannot be seen.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

__all__ = ["StreamStats", "StreamTracker", "Verdict"]

SEQ_MOD = 1 << 32
RESYNC = 50  # [samples] a number further than this from the expected one: a resync
STAMP_TOLERANCE = 1.0  # [s] delivery delay further than this from the baseline: untrusted
CLOCK_RESYNC = 10  # [-] that many untrusted stamps in a row: the sender's clock jumped


class Verdict:
    """What :meth:`StreamTracker.offer` decided about a datagram."""

    NEW = "new"
    DUPLICATE = "duplicate"
    REORDERED = "reordered"
    LATE = "late"
    UNUSABLE = "unusable"
    STRAY = "stray"


@dataclass
class StreamStats:
    """Counters of one stream (see the module docstring for their meaning)."""

    received: int = 0
    used: int = 0
    lost: int = 0
    duplicated: int = 0
    reordered: int = 0
    late: int = 0
    malformed: int = 0
    unusable: int = 0
    foreign: int = 0
    resyncs: int = 0
    stray: int = 0
    future_stamp: int = 0
    clock_resyncs: int = 0

    def as_dict(self) -> dict[str, int]:
        """The counters by name."""
        return dict(self.__dict__)


class StreamTracker:
    """Sequence and lateness tracking of one datagram stream.

    Parameters
    ----------
    period : float
        Nominal sample period of the stream [s] (gap-based loss counting, TSS1).
    late_after : float
        Delivery delay beyond the fastest recent one above which a datagram is late [s].
    window : int
        How many recent sequence numbers are remembered for duplicate detection [-].
    latency_window : int
        Samples per block of the windowed minimum of the delivery delay [-]; the
        minimum spans one to two blocks.
    block : int
        Sentences per re-anchoring of the lost count of an unsequenced stream [-].
    resync : int
        Sequence numbers further than this from the expected one resynchronise [-].
    stamp_tolerance : float
        Delivery delay further than this from the baseline: the stamp is untrusted [s].
    clock_resync : int
        Untrusted stamps in a row that re-anchor the baseline [-].
    """

    def __init__(
        self,
        period: float,
        late_after: float,
        window: int = 1024,
        latency_window: int = 500,
        block: int = 1000,
        resync: int = RESYNC,
        stamp_tolerance: float = STAMP_TOLERANCE,
        clock_resync: int = CLOCK_RESYNC,
    ) -> None:
        self.period = float(period)
        self.late_after = float(late_after)
        self.window = int(window)
        self.latency_window = int(latency_window)
        self.stats = StreamStats()
        self.newest: int | None = None
        self._seen: set[int] = set()
        self._order: deque[int] = deque()
        self._block_min = math.inf
        self._prev_min = math.inf
        self._block_n = 0
        self.block = int(block)
        self._t_anchor = math.nan  # first arrival of the current block [s]
        self._n_block = 0  # sentences received in the current block
        self._lost_closed = 0  # lost in the closed blocks
        self._last_payload = b""
        self.resync = int(resync)
        self.stamp_tolerance = float(stamp_tolerance)
        self.clock_resync = int(clock_resync)
        self._t_newest = math.nan  # arrival of the newest number [s]
        self._base = 0  # number taken as the reference at the last reset
        self._untrusted = 0  # stamps in a row further than stamp_tolerance from the baseline
        self._candidate: int | None = None  # a number that jumped, not yet followed

    # -- delivery delay ----------------------------------------------------
    def _restart_delay(self) -> None:
        """Forget the delivery-delay baseline (a new sender clock)."""
        self._block_min = self._prev_min = math.inf
        self._block_n = self._untrusted = 0

    def _excess_delay(self, stamp: float, arrival: float) -> float:
        """Delivery delay minus the windowed minimum of it [s] (0 for the fastest).

        NaN: the stamp is not trusted (a future stamp, see the module docstring).
        """
        d = arrival - stamp
        if not math.isfinite(d):
            return math.nan
        base = min(self._block_min, self._prev_min)
        if math.isfinite(base) and abs(d - base) > self.stamp_tolerance:
            self._untrusted += 1
            if self._untrusted < self.clock_resync:
                if d < base:
                    self.stats.future_stamp += 1
                    return math.nan
                return d - base  # more than a second late
            self.stats.clock_resyncs += 1  # the sender's clock jumped: start afresh
            self._restart_delay()
        else:
            self._untrusted = 0
        self._block_min = min(self._block_min, d)
        self._block_n += 1
        base = min(self._block_min, self._prev_min)
        if self._block_n >= self.latency_window:
            self._prev_min, self._block_min, self._block_n = self._block_min, math.inf, 0
        return d - base

    def _remember(self, seq: int) -> None:
        self._seen.add(seq)
        self._order.append(seq)
        if len(self._order) > self.window:
            self._seen.discard(self._order.popleft())

    def _reset(self, seq: int) -> None:
        self._seen.clear()
        self._order.clear()
        self.newest = self._base = seq
        self._remember(seq)

    # -- the decision ------------------------------------------------------
    def offer(
        self,
        seq: int | None,
        stamp: float | None,
        arrival: float,
        valid: bool = True,
        payload: bytes = b"",
    ) -> str:
        """Account for one intact datagram and return a :class:`Verdict`.

        Parameters
        ----------
        seq : int or None
            Its sequence number (None: the stream has none, e.g. TSS1).
        stamp : float or None
            Sender's timestamp [s] (None: none).
        arrival : float
            Receiver's clock on arrival [s].
        valid : bool
            The sender's validity flag.
        payload : bytes
            The raw datagram (duplicate detection when ``seq`` is None).

        Returns
        -------
        str
            :attr:`Verdict.NEW` if this is the newest usable sample, else why not.
        """
        st = self.stats
        st.received += 1
        if seq is None:
            verdict = self._offer_unsequenced(arrival, payload)
        else:
            verdict = self._offer_sequenced(seq, stamp, arrival)
        if verdict == Verdict.NEW and not valid:
            verdict = Verdict.UNUSABLE
        if verdict == Verdict.NEW:
            st.used += 1
        elif verdict == Verdict.DUPLICATE:
            st.duplicated += 1
        elif verdict == Verdict.REORDERED:
            st.reordered += 1
        elif verdict == Verdict.LATE:
            st.late += 1
        elif verdict == Verdict.STRAY:
            st.stray += 1
        else:
            st.unusable += 1
        return verdict

    def _late(self, stamp: float | None, arrival: float) -> bool:
        # an untrusted stamp (NaN) is never late: the sequence number decides
        return stamp is not None and self._excess_delay(stamp, arrival) > self.late_after

    def _offer_sequenced(self, seq: int, stamp: float | None, arrival: float) -> str:
        st = self.stats
        n = self.resync
        if self.newest is None:
            self._reset(seq)
            self._t_newest = arrival
            return Verdict.LATE if self._late(stamp, arrival) else Verdict.NEW
        ahead = (seq - self.newest) % SEQ_MOD
        if ahead == 0:
            return Verdict.DUPLICATE
        behind = SEQ_MOD - ahead
        if ahead < SEQ_MOD // 2:  # newer
            elapsed = (arrival - self._t_newest) / self.period
            if ahead <= n or abs(ahead - elapsed) <= n:  # the next one, after a gap or not
                self._candidate = None
                st.lost += ahead - 1
                self.newest = seq
                self._remember(seq)
                self._t_newest = arrival
                return Verdict.LATE if self._late(stamp, arrival) else Verdict.NEW
            return self._jump(seq, stamp, arrival)
        if behind > n:  # the sender restarted its numbering (or a wild number)
            return self._jump(seq, stamp, arrival)
        if seq in self._seen:
            return Verdict.DUPLICATE
        late = self._late(stamp, arrival)
        # it was counted lost at its gap (if it is after the reference): it is not
        if (seq - self._base) % SEQ_MOD < SEQ_MOD // 2 and st.lost > 0:
            st.lost -= 1
        self._remember(seq)
        return Verdict.LATE if late else Verdict.REORDERED

    def _jump(self, seq: int, stamp: float | None, arrival: float) -> str:
        """A number far from the expected one: a candidate, or the resync it confirms."""
        c = self._candidate
        if c is not None and 0 < (seq - c) % SEQ_MOD <= self.resync:
            self.stats.resyncs += 1
            self.stats.stray -= 1  # the candidate was the first of the new numbering
            self._candidate = None
            self._reset(seq)
            self._restart_delay()
            self._t_newest = arrival
            return Verdict.LATE if self._late(stamp, arrival) else Verdict.NEW
        self._candidate = seq
        return Verdict.STRAY

    def _offer_unsequenced(self, arrival: float, payload: bytes) -> str:
        if not math.isfinite(self._t_anchor):
            self._t_anchor = arrival
        expected = round((arrival - self._t_anchor) / self.period) + 1
        if payload and payload == self._last_payload and self._n_block >= expected:
            return Verdict.DUPLICATE
        self._n_block += 1
        self._last_payload = payload
        lost_now = max(0, expected - self._n_block)
        self.stats.lost = self._lost_closed + lost_now
        if self._n_block >= self.block:
            self._lost_closed += lost_now
            self._t_anchor, self._n_block = arrival, 1
        return Verdict.NEW
