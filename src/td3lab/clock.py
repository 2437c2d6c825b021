"""The phase clock: where a run's wall time goes, phase by phase (``train.time_phases``; ``td3lab bench``)."""

from __future__ import annotations

import time


class PhaseClock:
    """``lap(phase)`` charges the time since the previous lap to ``phase``.

    Laps are contiguous, so the phases add up to the loop's whole wall time; one lap costs a
    ``perf_counter`` call (well under a microsecond against a step of milliseconds).
    """

    def __init__(self) -> None:
        self.seconds: dict[str, float] = {}
        self.start = self._last = time.perf_counter()

    def lap(self, phase: str) -> None:
        now = time.perf_counter()
        self.seconds[phase] = self.seconds.get(phase, 0.0) + now - self._last
        self._last = now

    def summary(self, steps: int) -> dict:
        wall = self._last - self.start
        return {"steps": steps, "wall_s": wall, "seconds": dict(self.seconds),
                "us_per_step": {k: v / steps * 1e6 for k, v in self.seconds.items()} if steps else {}}


class NoClock:
    """The clock when phases are not timed: every lap is a no-op."""

    def lap(self, phase: str) -> None:
        pass


def clock_for(timed: bool) -> PhaseClock | NoClock:
    return PhaseClock() if timed else NoClock()
