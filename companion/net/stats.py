"""Bus counters, readable for reports.

Counted per receiving node, per frame: `sent` counts frames a node broadcast; `delivered`,
`dropped` (by fault injection) and `rejected` (by authentication or format, with reasons)
count (frame, receiver) pairs, so with n nodes one broadcast can be delivered n - 1 times.
Sum the nodes' stats with `BusStats.total` for a swarm-wide figure.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable
from dataclasses import dataclass, field


@dataclass(slots=True)
class BusStats:
    """Counters of one node (or a sum of nodes)."""

    sent: int = 0
    delivered: int = 0
    dropped_by: Counter[str] = field(default_factory=Counter)
    rejected_by: Counter[str] = field(default_factory=Counter)

    @property
    def dropped(self) -> int:
        return sum(self.dropped_by.values())

    @property
    def rejected(self) -> int:
        return sum(self.rejected_by.values())

    def drop(self, reason: str) -> None:
        self.dropped_by[reason] += 1

    def reject(self, reason: str) -> None:
        self.rejected_by[reason] += 1

    def report(self) -> dict[str, int]:
        """The report.json "network" block: {"sent", "delivered", "dropped", "rejected"}."""
        return {
            "sent": self.sent,
            "delivered": self.delivered,
            "dropped": self.dropped,
            "rejected": self.rejected,
        }

    def detail(self) -> dict[str, object]:
        """report() plus the reasons: {"dropped_by": {...}, "rejected_by": {...}}."""
        return {
            **self.report(),
            "dropped_by": dict(sorted(self.dropped_by.items())),
            "rejected_by": dict(sorted(self.rejected_by.items())),
        }

    @staticmethod
    def total(stats: Iterable[BusStats]) -> BusStats:
        """The sum of several nodes' counters."""
        out = BusStats()
        for s in stats:
            out.sent += s.sent
            out.delivered += s.delivered
            out.dropped_by.update(s.dropped_by)
            out.rejected_by.update(s.rejected_by)
        return out
