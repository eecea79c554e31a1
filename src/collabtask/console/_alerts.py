"""The alerts an operator must see, merged and acknowledgeable.

An alert is about one thing that the team decided or that went wrong --
``failed`` (the team gave a part up, with the reason), ``infeasible`` (a lead
found no feasible plan), ``relaxed`` (an award breaks a coupling constraint),
``reoffer`` (a part was re-offered: its assignee was challenged, or gave it
back), ``challenge`` (status reports of an unfinished part were missed),
``lead-lost`` (the lead of the latest record is lost), ``lost`` (a vehicle),
``duplicate`` (two vehicles hold one part).  Routine protocol steps (offers,
claims, bids, awards, status) are timeline rows, never alerts.

Repeats merge: one alert per ``(kind, mission, part, subject)``, with how many times
it happened, first and last time; each distinct occurrence (its *occurrence
key*: a record re-read every frame is one occurrence) counts once.  An
acknowledged alert comes back, unacknowledged, when it happens again.
"""

from __future__ import annotations

from collections import OrderedDict
from typing import Any

__all__ = ["SEVERITY", "AlertBook"]

SEVERITY = {
    "failed": "critical",
    "infeasible": "critical",
    "lead-lost": "critical",
    "lost": "critical",
    "duplicate": "critical",
    "relaxed": "warning",
    "reoffer": "warning",
    "challenge": "warning",
}
"""How loud each kind is (critical ones turn the badge red)."""


class AlertBook:
    """Alerts keyed by ``(kind, group, index)`` (module docstring)."""

    def __init__(self, maxlen: int = 300) -> None:
        self.maxlen = maxlen
        self._alerts: OrderedDict[str, dict[str, Any]] = OrderedDict()
        self._seen: set[tuple[Any, ...]] = set()
        self._seq = 0

    def add(
        self,
        kind: str,
        group: str,
        index: int,
        now: float,
        *,
        node: str,
        mission: str,
        role: str,
        detail: str,
        key: Any,
        subject: str = "",
    ) -> None:
        """One occurrence of an alert (counted once per distinct ``key``).

        ``subject`` splits one part's alerts of a kind by what they are about
        (the challenged assignee: two vehicles challenged are two alerts).
        """
        occurrence = (kind, group, index, subject, key)
        if occurrence in self._seen:
            return
        self._seen.add(occurrence)
        self._seq += 1
        aid = f"{kind}:{group}:{index}" + (f":{subject}" if subject else "")
        cur = self._alerts.get(aid)
        if cur is None:
            cur = self._alerts[aid] = {
                "id": aid,
                "kind": kind,
                "severity": SEVERITY.get(kind, "warning"),
                "group": group,
                "index": index,
                "first": round(now, 3),
                "count": 0,
            }
            while len(self._alerts) > self.maxlen:
                self._alerts.popitem(last=False)
        cur.update(
            seq=self._seq,
            last=round(now, 3),
            node=node,
            mission=mission,
            role=role,
            detail=detail,
            acked=False,
        )
        cur["count"] += 1

    def ack(self, ids: list[str] | None = None) -> int:
        """Acknowledge these alerts (``None``: all); returns how many were unacknowledged."""
        n = 0
        for aid, a in self._alerts.items():
            if (ids is None or aid in ids) and not a["acked"]:
                a["acked"] = True
                n += 1
        return n

    def __contains__(self, aid: str) -> bool:
        return aid in self._alerts

    def listing(self) -> list[dict[str, Any]]:
        """Every alert, oldest occurrence first (JSON-ready copies)."""
        return sorted((dict(a) for a in self._alerts.values()), key=lambda a: a["seq"])
