"""Progress display: a live bar in a terminal, a plain status line every N seconds elsewhere."""

from __future__ import annotations

import sys
import time
from typing import TextIO

from tqdm import tqdm

from td3lab.text import num as _num


def steps_left(global_step: int, total_steps: int, episode: int = 0, total_episodes: int | None = None) -> float:
    """Env steps to the budget reached first: the step budget, or the episode budget at the run's mean episode
    length so far."""
    left = float(total_steps - global_step)
    if total_episodes is not None and episode > 0:
        left = min(left, (total_episodes - episode) * global_step / episode)
    return max(left, 0.0)


class Progress:
    def __init__(self, total: int, initial: int, label: str, every_s: float,
                 stream: TextIO | None = None, window: int = 100, total_episodes: int | None = None) -> None:
        self.total_episodes = total_episodes  # train.total_episodes: the ETA is to whichever budget comes first
        self.stream = stream or sys.stderr
        self.window = window  # episodes in the moving average (env.solve_window): the field is named after it
        self.total = total
        self.label = label
        self.every_s = every_s
        self.tty = self.stream.isatty()
        self._last_print = time.monotonic()
        self._bar = (tqdm(total=total, initial=initial, unit="step", dynamic_ncols=True, file=self.stream,
                          desc=label, smoothing=0.05) if self.tty else None)
        self._shown = initial

    def update(self, global_step: int, episode: int, last_return: float | None, avg: float | None,
               last_eval: float | None, steps_per_s: float | None, avg_of: int | None = None) -> None:
        """``avg``: the mean of the last ``avg_of`` training returns (``window`` once the window is full)."""
        partial = f" ({avg_of} ep)" if avg_of is not None and avg_of < self.window and avg is not None else ""
        of = f"/{self.total_episodes}" if self.total_episodes is not None else ""
        fields = (f"ep {episode}{of} | return {_num(last_return)} | avg{self.window} {_num(avg)}{partial} | "
                  f"eval {_num(last_eval)}")
        if self._bar is not None:
            self._bar.update(global_step - self._shown)
            self._shown = global_step
            self._bar.set_postfix_str(fields, refresh=False)
            return
        now = time.monotonic()
        done = global_step >= self.total or (self.total_episodes is not None and episode >= self.total_episodes)
        due = now - self._last_print >= self.every_s or done
        if not due or global_step == self._shown:
            return
        self._last_print, self._shown = now, global_step
        rate = f"{steps_per_s:.0f} steps/s" if steps_per_s else "- steps/s"
        left = steps_left(global_step, self.total, episode, self.total_episodes)
        eta = f"ETA {left / steps_per_s / 60:.1f} min" if steps_per_s else "ETA -"
        print(f"[{self.label}] step {global_step}/{self.total} | {fields} | {rate} | {eta}",
              file=self.stream, flush=True)

    def note(self, message: str) -> None:
        print(f"[{self.label}] {message}", file=self.stream, flush=True)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
