"""One student's edits and the plot frames that answer them: latency, stale frames, the end.

The student sends values, each one a *candidate* of its probe (an index into the values the
probe can tell apart; index 0 is the value the page started with). Every plot frame is decoded
to the candidate it shows. A frame answers the most recent edit of that candidate, and with
it every earlier edit still waiting: a coalescing studio skips values that a newer one
overtook, and the student feels the plot catch up with their hand. So the latency of edit j is
the time from sending it to the first frame that shows it or a newer edit. A frame that shows
an edit older than one already shown is *stale* (the plot jumped back), one that shows the
same edit again is a *repeat*; neither is an answer.
"""

from __future__ import annotations

from dataclasses import dataclass, field

__all__ = ["EditLog", "Outcome"]


@dataclass(frozen=True)
class Outcome:
    """What one decoded frame was."""

    kind: str
    """"answer", "repeat", "stale" or "unmatched" (shows a candidate never sent)."""
    edit: int
    """Position of the edit it shows in the send order (-1: the starting value; -2:
    unmatched)."""
    answered: int
    """Edits this frame answered (0 unless an answer)."""


@dataclass
class EditLog:
    """Sends and answers of one student (times from one monotonic clock, seconds)."""

    sent_at: list[float] = field(default_factory=list)
    """Send time of each edit, in order."""
    sent_candidate: list[int] = field(default_factory=list)
    """Candidate index of each edit."""
    latencies: list[float] = field(default_factory=list)
    """Latency of each answered edit, in edit order [s]."""
    answer_times: list[float] = field(default_factory=list)
    """Receive time of every answering frame."""
    shown_exactly: int = 0
    """Edits whose own value a frame showed (the rest were overtaken)."""
    stale: int = 0
    """Frames that showed an edit older than one already shown."""
    repeats: int = 0
    """Frames that showed the edit already shown."""
    unmatched: int = 0
    """Frames that decoded to a candidate this student never sent."""
    answered_upto: int = -1
    """Position of the newest edit shown so far (-1: none yet)."""
    last_shown: int | None = None
    """Edit position the latest decoded frame showed (-1: the starting value)."""
    _last_pos: dict[int, int] = field(default_factory=dict)

    def send(self, t: float, candidate: int) -> None:
        """Record that the student sent ``candidate`` at time ``t``."""
        self._last_pos[candidate] = len(self.sent_at)
        self.sent_at.append(t)
        self.sent_candidate.append(candidate)

    def observe(self, t: float, candidate: int) -> Outcome:
        """Record a plot frame received at ``t`` that shows ``candidate``."""
        if candidate in self._last_pos:
            pos = self._last_pos[candidate]
        elif candidate == 0:
            pos = -1
        else:
            self.unmatched += 1
            return Outcome("unmatched", -2, 0)
        self.last_shown = pos
        if pos > self.answered_upto:
            first = self.answered_upto + 1
            for j in range(first, pos + 1):
                self.latencies.append(t - self.sent_at[j])
            self.answered_upto = pos
            self.shown_exactly += 1
            self.answer_times.append(t)
            return Outcome("answer", pos, pos + 1 - first)
        if pos == self.answered_upto:
            self.repeats += 1
            return Outcome("repeat", pos, 0)
        self.stale += 1
        return Outcome("stale", pos, 0)

    @property
    def sent(self) -> int:
        """Edits sent."""
        return len(self.sent_at)

    @property
    def never_answered(self) -> int:
        """Edits that no frame showed, nor any newer edit."""
        return self.sent - (self.answered_upto + 1)

    @property
    def last_ok(self) -> bool:
        """Whether the latest decoded frame shows the last edit sent (True with no edits
        when it shows the starting value)."""
        return self.last_shown == self.sent - 1
