"""Replay protection: per-sender boot epoch, counter window and a time window.

Every frame carries (epoch, counter, sent_s), all covered by the HMAC tag:

- epoch: the sender's boot epoch, the milliseconds of its clock when it started
  (`epoch_at(now_s)`). It only ever grows across restarts of one sender.
- counter: 1, 2, 3, ... within one epoch.
- sent_s: the sender's clock when it sealed the frame.

A receiver accepts a verified frame when
1. |now_s - sent_s| <= window_s (else "outside_window"): an old capture is useless after
   window_s, whatever its epoch;
2. its epoch is newer than the newest epoch seen from that sender: a restarted sender starts
   over at counter 1 with a larger epoch and is accepted at once (no lock-out by its old
   counter); the old epoch's frames are refused from then on ("old_epoch");
3. in the current epoch, its counter is new: above the newest, or within the last
   REORDER_WINDOW counters and not seen yet ("replayed" if seen, "stale_counter" if older),
   so delay and jitter may reorder frames without losing them.

A sender's state is forgotten once the newest sent_s accepted from it is more than window_s
behind now: every frame accepted before would fail rule 1 anyway, so nothing replayable is
lost, and a sender whose clock went backwards across a restart (a smaller epoch) rejoins
after at most one window of silence.

Residual risk, by design: a receiver that itself just started, holding no state, accepts one
copy of a genuine frame that is at most window_s old.
"""

from __future__ import annotations

from dataclasses import dataclass

REORDER_WINDOW = 64
DEFAULT_WINDOW_S = 10.0
_WINDOW_MASK = (1 << REORDER_WINDOW) - 1


def epoch_at(now_s: float) -> int:
    """A boot epoch from the sender's clock at start: milliseconds, grows across restarts."""
    return max(0, int(now_s * 1000.0))


@dataclass(slots=True)
class _SenderState:
    epoch: int
    newest: int  # highest counter accepted in this epoch
    seen: int  # bit i set: counter newest - i was accepted
    newest_sent_s: float


class ReplayGuard:
    """Decides whether a verified frame is fresh; pure apart from its per-sender memory."""

    def __init__(self, window_s: float = DEFAULT_WINDOW_S) -> None:
        if not window_s > 0:
            raise ValueError("window_s must be positive")
        self.window_s = window_s
        self._senders: dict[int, _SenderState] = {}

    def check(self, sender_id: int, epoch: int, counter: int, sent_s: float, now_s: float) -> str | None:
        """Return None and remember the frame if fresh, else the rejection reason."""
        if abs(now_s - sent_s) > self.window_s:
            return "outside_window"
        state = self._senders.get(sender_id)
        if state is not None and now_s - state.newest_sent_s > self.window_s:
            state = None  # expired: see the module docstring
        if state is None or epoch > state.epoch:
            self._senders[sender_id] = _SenderState(epoch, counter, 1, sent_s)
            return None
        if epoch < state.epoch:
            return "old_epoch"
        if counter > state.newest:
            shift = counter - state.newest
            # a jump past the window leaves only this counter: no shift by 2^30 bits (0.2 s, 286 MB)
            kept = (state.seen << shift) & _WINDOW_MASK if shift < REORDER_WINDOW else 0
            state.seen = kept | 1
            state.newest = counter
        else:
            age = state.newest - counter
            if age >= REORDER_WINDOW:
                return "stale_counter"
            if state.seen >> age & 1:
                return "replayed"
            state.seen |= 1 << age
        state.newest_sent_s = max(state.newest_sent_s, sent_s)
        return None

    def forget(self, sender_id: int) -> None:
        """Drop what is known about one sender (e.g. an aircraft removed from the swarm)."""
        self._senders.pop(sender_id, None)
