"""Where a td3lab training step's time goes: the loop's own phase times (``train.time_phases``, read from a
timed run) as microseconds a step, with what no phase explains, for the median run alone and two at once."""

from __future__ import annotations


def step_breakdown(phases: dict) -> dict[str, float]:
    """Microseconds a step in each phase, and what no phase explains: the step measured by the loop's own wall
    clock minus the sum of the phases."""
    parts = dict(phases["us_per_step"])
    parts["unaccounted"] = phases["wall_s"] / phases["steps"] * 1e6 - sum(parts.values())
    return parts


def median_breakdowns(singles: list[dict], pairs: list[list[dict]]) -> dict[str, dict[str, float]]:
    """The step breakdown of the median run alone (of ``singles``) and of the median run of two at once (of every
    run of ``pairs``), each run's phases as ``td3lab_end_to_end`` returns them."""
    median_run = sorted(singles, key=lambda p: p["steps_per_s"])[len(singles) // 2]
    paired = sorted((p for pair in pairs for p in pair), key=lambda p: p["steps_per_s"])[len(pairs)]
    return {"step_breakdown_us": step_breakdown(median_run), "two_run_step_breakdown_us": step_breakdown(paired)}
