"""The benchmarks' one timing loop: variants timed in turn, round after round, so that a drift of the machine
hits every variant alike (speed_levers.py and update_levers.py print its rates side by side)."""

from __future__ import annotations

import time


def interleaved_rates(agents: dict, run, rounds: int, slot_s: float, warmup: int = 0) -> dict[str, list[float]]:
    """Each agent's updates/s in each of ``rounds`` rounds: in a round every agent in turn gets ``warmup`` untimed
    calls of ``run(agent)``, then as many timed calls as fit in ``slot_s`` seconds; ``run`` returns the number of
    updates it made."""
    rates: dict[str, list[float]] = {name: [] for name in agents}
    for _ in range(rounds):
        for name, agent in agents.items():
            for _ in range(warmup):
                run(agent)
            n, t0 = 0, time.perf_counter()
            while time.perf_counter() - t0 < slot_s:
                n += run(agent)
            rates[name].append(n / (time.perf_counter() - t0))
    return rates
