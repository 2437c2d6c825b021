"""Where a td3lab training step's time goes: the loop's own phase times (``train.time_phases``, read from a
timed run) as microseconds a step, with what no phase explains, for the median run alone and two at once; and,
for the study mode, the loop's phases gathered into a few groups, the update split into its GEMMs and the rest."""

from __future__ import annotations

# Every phase the loop times (loop.py, its ``clock.lap`` names), and the group it is reported in. The loop owns the
# names: one it writes that is missing here fails ``group_phases`` with its name, never dropped.
PHASE_GROUPS = {
    "env step": "env",
    "acting": "acting",
    "update: critic, actor, targets": "update",
    "update: critic only": "update",
    "evaluation": "evaluation",
    "buffer add": "buffer",
    "batch sampling": "buffer",
    "loss logging": "logging",
    "episode end and reset": "logging",  # the episode's row, status, progress, snapshots, and the env reset
    "checkpoint": "checkpoints",
}
# Phases an earlier td3lab timed (a --train-cmd of an older checkout): until the update schedule became data, the
# episode schedule timed an episode's block as one phase, its batch sampling and loss logging inside, and a
# checkpoint inside "episode end and reset". Their group is the one their bulk belongs to.
EARLIER_PHASES = {"update block": "update"}
GEMM, UPDATE_REST, UNACCOUNTED = "update: GEMM (estimate)", "update: rest", "unaccounted"
# The groups in the order they are reported; together they are the step's wall time.
GROUPS = ("env", "acting", GEMM, UPDATE_REST, "evaluation", "buffer", "logging", "checkpoints", UNACCOUNTED)


class UnknownPhase(ValueError):
    """A phase of phase_times.json that no group of PHASE_GROUPS holds."""


def step_breakdown(phases: dict) -> dict[str, float]:
    """Microseconds a step in each phase, and what no phase explains: the step measured by the loop's own wall
    clock minus the sum of the phases."""
    parts = dict(phases["us_per_step"])
    parts["unaccounted"] = phases["wall_s"] / phases["steps"] * 1e6 - sum(parts.values())
    return parts


def group_phases(phases: dict, gemm_us_per_step: float) -> dict[str, float]:
    """Microseconds a step in each of GROUPS, from a run's phase_times.json (``phases``): every phase in its group
    of PHASE_GROUPS, the update split into ``gemm_us_per_step`` (an estimate of its GEMMs, from their FLOPs and a
    measured rate) and the rest, and what no phase explains (the loop's wall a step minus every phase). The groups
    sum to the wall a step. A phase in no group raises UnknownPhase naming it."""
    known = {**PHASE_GROUPS, **EARLIER_PHASES}
    unknown = sorted(set(phases["us_per_step"]) - set(known))
    if unknown:
        raise UnknownPhase(f"phase_times.json holds phase(s) {', '.join(map(repr, unknown))} that no group of "
                           "td3lab.bench.phases.PHASE_GROUPS holds: add each to a group")
    sums = {group: 0.0 for group in [*known.values(), UNACCOUNTED]}
    for phase, us in phases["us_per_step"].items():
        sums[known[phase]] += us
    sums[UNACCOUNTED] = phases["wall_s"] / phases["steps"] * 1e6 - sum(phases["us_per_step"].values())
    update = sums.pop("update")
    sums[GEMM], sums[UPDATE_REST] = gemm_us_per_step, update - gemm_us_per_step
    return {group: sums[group] for group in GROUPS}


def median_breakdowns(singles: list[dict], pairs: list[list[dict]]) -> dict[str, dict[str, float]]:
    """The step breakdown of the median run alone (of ``singles``) and of the median run of two at once (of every
    run of ``pairs``), each run's phases as ``td3lab_end_to_end`` returns them."""
    median_run = sorted(singles, key=lambda p: p["steps_per_s"])[len(singles) // 2]
    paired = sorted((p for pair in pairs for p in pair), key=lambda p: p["steps_per_s"])[len(pairs)]
    return {"step_breakdown_us": step_breakdown(median_run), "two_run_step_breakdown_us": step_breakdown(paired)}
