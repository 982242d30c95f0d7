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
- **malformed**: counted by the caller, which owns the decoding.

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
RESYNC = 10_000  # [samples] a jump this far back (or forward) means the sender restarted


class Verdict:
    """What :meth:`StreamTracker.offer` decided about a datagram."""

    NEW = "new"
    DUPLICATE = "duplicate"
    REORDERED = "reordered"
    LATE = "late"
    UNUSABLE = "unusable"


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
    resyncs: int = 0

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
    """

    def __init__(
        self,
        period: float,
        late_after: float,
        window: int = 1024,
        latency_window: int = 500,
        block: int = 1000,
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

    # -- delivery delay ----------------------------------------------------
    def _excess_delay(self, stamp: float, arrival: float) -> float:
        """Delivery delay minus the windowed minimum of it [s] (0 for the fastest)."""
        d = arrival - stamp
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
        self.newest = seq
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
            late = stamp is not None and self._excess_delay(stamp, arrival) > self.late_after
            verdict = self._offer_sequenced(seq, late)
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
        else:
            st.unusable += 1
        return verdict

    def _offer_sequenced(self, seq: int, late: bool) -> str:
        st = self.stats
        if self.newest is None:
            self._reset(seq)
            return Verdict.LATE if late else Verdict.NEW
        ahead = (seq - self.newest) % SEQ_MOD
        if ahead == 0:
            return Verdict.DUPLICATE
        if ahead < SEQ_MOD // 2:  # newer
            if ahead > RESYNC:
                st.resyncs += 1
                self._reset(seq)
            else:
                st.lost += ahead - 1
                self.newest = seq
                self._remember(seq)
            return Verdict.LATE if late else Verdict.NEW
        behind = SEQ_MOD - ahead
        if behind > RESYNC:  # the sender restarted its numbering
            st.resyncs += 1
            self._reset(seq)
            return Verdict.LATE if late else Verdict.NEW
        if seq in self._seen:
            return Verdict.DUPLICATE
        if behind <= self.window:  # it was counted lost at the gap: it is not
            st.lost -= 1
            self._remember(seq)
        return Verdict.LATE if late else Verdict.REORDERED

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
