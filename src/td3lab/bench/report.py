"""The bench's verdicts and its text: the targets (met, or what it would take), the table ``td3lab bench``
prints, the ``--envs`` table and the ``--study`` table."""

from __future__ import annotations

from td3lab.bench.phases import GROUPS

TARGETS = {"ratio_vs_sb3": 2.0, "ratio_vs_sb3_flushed": 1.6, "roofline_fraction": 0.75, "two_run_scaling": 1.8}
# Each SB3 reference (references.SB3_REFERENCES): its row's label, and its name beside td3lab's ratio to it.
SB3_LABELS = {"sb3": ("SB3 TD3 end to end, same state", "SB3 default"),
              "sb3_flushed": ("SB3 TD3, denormals flushed", "SB3 flushed")}


def targets(r: dict) -> dict:
    """Each target: met or not, and where not, what it would take in microseconds a step."""
    out = {}
    for key, goal in TARGETS.items():
        value = r.get(key)
        out[key] = {"target": goal, "value": value, "met": value is not None and value >= goal}
    step_us = 1e6 / r["td3lab_steps_per_s"]
    parts = r["step_breakdown_us"]
    update_us = sum(v for k, v in parts.items() if k.startswith("update"))
    for name in SB3_LABELS:
        key = f"ratio_vs_{name}"
        if key in out and r.get(f"{name}_steps_per_s"):
            out[key]["step_us_needed"] = 1e6 / (TARGETS[key] * r[f"{name}_steps_per_s"])
            out[key]["step_us_now"] = step_us
            out[key]["update_us_now"] = update_us
            out[key]["update_us_at_roofline"] = 1e6 / r["roofline_updates_per_s"]
            out[key]["rest_of_step_us_now"] = step_us - update_us
    out["roofline_fraction"]["update_us_now"] = 1e6 / r["update_per_s"]
    out["roofline_fraction"]["update_us_needed"] = 1e6 / (TARGETS["roofline_fraction"] * r["roofline_updates_per_s"])
    return out


def format_results(r: dict) -> str:
    m = r["machine"]
    na = "not installed (pip install -e '.[bench]')"
    commit = (m.get("commit") or "no git checkout")[:10] + (" (dirty)" if m.get("dirty") else "")
    rows = [
        ("machine", f"{m['cpu']}, {m['cores']} cores, torch {m['torch']}, {r['threads']} thread(s) a process"),
        ("date, commit", f"{r['date']}, {commit}"),
        ("state measured", f"replay buffer of {r['prefill_rows']:,} rows, past the warm-up, "
                           f"{r['train_steps_timed']} steps timed, evaluation off"),
        ("FLOPs per update", f"{r['flops_per_update'] / 1e6:.0f} MFLOP"),
        ("matmul rate on the update's shapes", ", ".join(f"{k} {v:.1f}" for k, v in r["matmul_gflops_by_kind"].items())
         + f" GFLOP/s (best {r['matmul_gflops']:.1f})"),
        ("roofline", f"{r['roofline_updates_per_s']:.0f} updates/s ({1e6 / r['roofline_updates_per_s']:.0f} us)"),
        ("td3lab update alone (fast, trains)", f"{r['update_per_s']:.0f} updates/s ({r['roofline_fraction']:.0%} of "
                                               f"roofline)"),
        ("td3lab update alone (readable)", f"{r['readable_update_per_s']:.0f} updates/s "
                                           f"(fast = {r['update_per_s'] / r['readable_update_per_s']:.2f}x)"),
        ("td3lab end to end, BipedalWalker-v3", f"{r['td3lab_steps_per_s']:.1f} env steps/s ("
         + ", ".join(f"{x:.1f}" for x in r["samples"]["td3lab"]) + ")"),
        # A JSON written before a measurement existed (the episode schedule, SB3 flushed) has no row for it.
        *([("td3lab, train.update_every=episode", f"{r['episode_schedule_steps_per_s']:.1f} env steps/s ("
            + ", ".join(f"{x:.1f}" for x in r["samples"]["episode_schedule"])
            + f"); / per-step {r['episode_vs_step']:.2f}x (median of pairs)")] if "episode_schedule_steps_per_s" in r
          else []),
        *((label, (f"{r[f'{name}_steps_per_s']:.1f} env steps/s ("
                   + ", ".join(f"{x:.1f}" for x in r["samples"][name]) + ")") if r.get(f"{name}_steps_per_s") else na)
          for name, (label, _) in SB3_LABELS.items() if f"{name}_steps_per_s" in r),
        ("td3lab / SB3 (median of pairs)", ", ".join(f"{r[f'ratio_vs_{name}']:.2f}x vs {short}"
                                                     for name, (_, short) in SB3_LABELS.items()
                                                     if r.get(f"ratio_vs_{name}")) or "-"),
        ("two td3lab runs at once", f"{r['two_run_steps_per_s']:.1f} env steps/s aggregate, "
         f"{r['two_run_scaling']:.2f}x one run"),
    ]
    rows += [(f"real run {d}", f"{v:.1f} env steps/s between evaluations past 100k steps" if v else "too short")
             for d, v in r.get("real_runs", {}).items()]
    width = max(len(k) for k, _ in rows)
    lines = [f"{k.ljust(width)}  {v}" for k, v in rows]
    for title, key in (("one training step (one run), where the time goes:", "step_breakdown_us"),
                       ("one training step (two runs at once):", "two_run_step_breakdown_us")):
        parts = r[key]
        total = sum(parts.values())
        lines.append(f"{title} {total:.0f} us")
        lines += [f"  {k.ljust(32)} {v:8.0f} us  {v / total:6.1%}" for k, v in parts.items()]
    lines.append("targets:")
    key_width = max(len(key) for key in r["targets"])
    for key, t in r["targets"].items():
        value = "-" if t["value"] is None else f"{t['value']:.2f}"
        line = f"  {key.ljust(key_width)} {value} (target {t['target']}): {'met' if t['met'] else 'not met'}"
        if key.startswith("ratio_vs_") and not t["met"] and "step_us_needed" in t:
            line += (f"; needs {t['step_us_needed']:.0f} us a step, is {t['step_us_now']:.0f}: the update "
                     f"{t['update_us_now']:.0f} us (its GEMMs alone at the measured rate "
                     f"{t['update_us_at_roofline']:.0f}), the rest {t['rest_of_step_us_now']:.0f} us")
        if key == "roofline_fraction" and not t["met"]:
            line += f"; needs {t['update_us_needed']:.0f} us an update, is {t['update_us_now']:.0f}"
        lines.append(line)
    return "\n".join(lines)


def format_env_costs(r: dict) -> str:
    lines = [f"env steps/s of a baseline run past its warm-up ({r['train_steps']} steps, {r['threads']} thread, one "
             f"run at a time; {r['cpu']}); ratio to {r['reference']}, measured first and last"]
    for env, v in r["envs"].items():
        lines.append(f"  {env:16s} {v['steps_per_s']:8.1f} steps/s   x{v['ratio_to_reference']:.2f}")
    return "\n".join(lines)



def _code(c: dict) -> str:
    """A commit as the text shows it: 10 characters, dirty or not, or what stands for it."""
    return (c.get("commit") or c.get("source") or "no git checkout")[:10] + (" (dirty)" if c.get("dirty") else "")


def _evaluations(p: dict) -> str:
    """A protocol's evaluations a run in the window, and their episodes' mean length (their cost scales with it)."""
    counts = "/".join(str(c) for c in sorted({run["evaluations"] for run in p["runs"]}))
    lengths = [run["eval_length_mean"] for run in p["runs"] if run["eval_length_mean"] is not None]
    return f"{counts}, {sum(lengths) / len(lengths):.0f}-step episodes" if lengths else counts


def format_study(r: dict) -> str:
    """``td3lab bench --study``'s text: the machine and what ran, then a column a protocol: the step split into
    groups (the mean of its runs, us and percent of the step), each run's steps/s and the window's evaluations."""
    m, s, protocols = r["machine"], r["sizes"], r["protocols"]
    codes = sorted({_code(run["code"]) for p in protocols.values() for run in p["runs"]})
    cfg = next(iter(protocols.values()))["config"]
    lines = [
        f"machine       {m['cpu']}, {m['cores']} cores, torch {m['torch']}",
        f"date, commit  {r['date']}, the bench's {_code(m)}; the runs' {', '.join(codes)} ({r['train_cmd']})",
        f"study mode    {len(r['seeds'])} td3lab-train runs at once (seeds {', '.join(map(str, r['seeds']))}), "
        f"{r['threads']} thread(s) each, {cfg['env.id']}, buffer of {cfg['agent.buffer_size']:,} rows holding "
        f"{s['prefill']:,} at the start",
        f"window        {s['steps']:,} steps a run: an evaluation of {s['eval_episodes']} episode(s) every "
        f"{s['eval_every']:,} steps, a checkpoint every {s['checkpoint_every']:,}",
        f"GEMM rate     {r['matmul_gflops']:.1f} GFLOP/s on the update's shapes, {r['flops_per_update'] / 1e6:.0f} "
        f"MFLOP an update: 'update: GEMM (estimate)' is their ratio, {r['gemm_us_per_step']:.0f} us a step",
        "a step, where the time goes (the mean of the runs):",
    ]
    rows = [(g, [f"{p['split_us'][g]:.0f} us {p['split_pct'][g]:5.1f}%" for p in protocols.values()])
            for g in GROUPS]
    rows += [("step (the loop's wall)", [f"{p['step_us']:.0f} us {100:5.1f}%" for p in protocols.values()]),
             ("steps/s a run", [", ".join(f"{v:.1f}" for v in p["steps_per_s"]) + f" (mean {p['steps_per_s_mean']:.1f})"
                                for p in protocols.values()]),
             ("evaluations a run", [_evaluations(p) for p in protocols.values()])]
    width = max(len(label) for label, _ in rows)
    col = max(len(c) for _, cells in rows for c in [*cells, *protocols]) + 3
    lines.append("  " + " " * width + "".join(name.rjust(col) for name in protocols))
    lines += ["  " + label.ljust(width) + "".join(c.rjust(col) for c in cells) for label, cells in rows]
    return "\n".join(lines)


def speed_block(bench: dict, study: dict, sources: list[str]) -> str:
    """The README's speed figures, between its ``results:speed`` markers: td3lab against both SB3 references and
    its roofline (``td3lab bench --json``), and a study's runs two at a time (``td3lab bench --study --json``),
    each with its machine, commit and n. ``sources`` are the two JSONs' paths, named in the start marker."""
    m, sm = bench["machine"], study["machine"]
    n = len(bench["samples"]["td3lab"])
    rows = [("end to end, one run", f"{bench['td3lab_steps_per_s']:.1f} env steps/s",
             f"SB3's TD3 at its defaults: {bench['sb3_steps_per_s']:.1f}", f"{bench['ratio_vs_sb3']:.2f}x"),
            ("", "", f"SB3's TD3, denormals flushed: {bench['sb3_flushed_steps_per_s']:.1f}",
             f"{bench['ratio_vs_sb3_flushed']:.2f}x"),
            ("the update alone", f"{bench['update_per_s']:.0f} updates/s",
             f"its GEMMs at this CPU's rate (the roofline): {bench['roofline_updates_per_s']:.0f}",
             f"{bench['roofline_fraction']:.0%}")]
    runs = {p: len(v["runs"]) for p, v in study["protocols"].items()}
    for name, p in study["protocols"].items():
        rows.append((f"a study's runs, two at once, `protocol={name}`",
                     f"{p['steps_per_s_mean']:.1f} env steps/s a run",
                     "each run: " + ", ".join(f"{v:.1f}" for v in p["steps_per_s"]), ""))
    met = bench["targets"]
    verdicts = ", ".join(f"{key} {t['value']:.2f} (target {t['target']}: {'met' if t['met'] else 'not met'})"
                         for key, t in met.items())
    same = "the same CPU kind" if m["cpu"] == sm["cpu"] else f"another CPU kind ({sm['cpu']}): compare neither with it"
    lines = [f"<!-- results:speed:start (td3lab speed {' '.join(sources)} --readme README.md) -->",
             "| measured | td3lab | reference | td3lab / reference |", "|---|---|---|---|",
             *(f"| {a} | {b} | {c} | {d} |" for a, b, c, d in rows), "",
             f"- `td3lab bench`: {m['cpu']}, {m['cores']} cores, torch {m['torch']}, one thread a process, "
             f"{bench['date']}, commit {_code(m)}; a replay buffer of {bench['prefill_rows']:,} rows, "
             f"{bench['train_steps_timed']:,} steps timed a run, evaluation off; each figure the median of {n} "
             "repeats, td3lab and both SB3s alternated in one run, a ratio the median of its pairs.",
             f"- `td3lab bench --study`: {sm['cpu']} ({same}), {study['date']}, commit {_code(sm)}; two real runs at "
             f"once with evaluations and checkpoints, n = {'/'.join(str(v) for v in sorted(set(runs.values())))} "
             "runs a loop, the mean of them.",
             f"- Targets: {verdicts}.",
             "<!-- results:speed:end -->"]
    return "\n".join(lines)


def _runs_code(p: dict) -> str:
    """The commit(s) that trained a protocol's runs, 7 characters each (what a comparison's column is named by)."""
    return ", ".join(sorted({_code(run["code"])[:7] + (" (dirty)" if run["code"].get("dirty") else "")
                             for run in p["runs"]}))


def study_comparison(pairs: list[tuple[dict, dict]], sources: list[str], page: str, name: str) -> str:
    """A markdown block comparing study-mode benches (``td3lab bench --study --json``) two by two, a row a loop
    both of a pair timed: each side's runs' code, steps/s a run (each run, their mean), the ratio of the means,
    and the GEMM rate, the update and the evaluation each side measured. ``sources`` are the JSONs' paths in
    the pairs' order (A1 B1 A2 B2 ...), named in the start marker with ``page`` and the block's ``name``."""
    rows = []
    for a, b in pairs:
        for loop in (p for p in a["protocols"] if p in b["protocols"]):
            pa, pb = a["protocols"][loop], b["protocols"][loop]
            window = (f"{a['date']}, {a['machine']['cpu']}, {a['sizes']['steps'] // 1000}k-step window"
                      if a["sizes"]["steps"] == b["sizes"]["steps"] else
                      f"{a['date']}, {a['machine']['cpu']}, {a['sizes']['steps']:,} / {b['sizes']['steps']:,} steps")
            cells = [window, f"`{loop}`"]
            for p in (pa, pb):
                cells.append(f"{_runs_code(p)}: " + ", ".join(f"{v:.1f}" for v in p["steps_per_s"])
                             + f" (**{p['steps_per_s_mean']:.1f}**)")
            cells.append(f"{pa['steps_per_s_mean'] / pb['steps_per_s_mean']:.2f}")
            cells.append(f"{a['matmul_gflops']:.1f}, {b['matmul_gflops']:.1f}")
            for group in ("update", "evaluation"):
                us = [sum(v for k, v in p["split_us"].items() if k.split(":")[0] == group) for p in (pa, pb)]
                cells.append(f"{us[0]:.0f}, {us[1]:.0f}")
            rows.append(cells)
    cpus = sorted({r["machine"]["cpu"] for pair in pairs for r in pair})
    n = sorted({len(r["protocols"][p]["runs"]) for pair in pairs for r in pair for p in r["protocols"]})
    return "\n".join([
        f"<!-- results:{name}:start (td3lab speed-compare {' '.join(sources)} --readme {page} --name {name}) -->",
        "| bench (date, CPU, window) | loop | A: code, steps/s a run (mean) | B: code, steps/s a run (mean) | A / B "
        "| GEMM rate A, B (GFLOP/s) | update A, B (us a step) | evaluation A, B (us a step) |",
        "|---|---|---|---|---|---|---|---|",
        *("| " + " | ".join(c) + " |" for c in rows), "",
        f"n = {'/'.join(map(str, n))} runs a side, side by side (two at once), one bench a side: A and B ran in turn, "
        f"not alternated; {'one CPU kind' if len(cpus) == 1 else 'CPU kinds ' + ', '.join(cpus) + ': mixed'}. "
        "The update is its GEMMs at the rate the bench measured plus the rest.",
        f"<!-- results:{name}:end -->"])


# What a bench's JSON holds that the other kinds do not, and the text its kind prints.
BENCH_KINDS = {"protocols": ("td3lab bench --study --json", format_study),
               "envs": ("td3lab bench --envs --json", format_env_costs),
               "td3lab_steps_per_s": ("td3lab bench --json", format_results)}


def bench_kind(r: dict) -> str | None:
    """The key that tells ``r``'s kind of bench JSON (a key of BENCH_KINDS), None where it is none of them."""
    return next((key for key in BENCH_KINDS if key in r), None)


def text_block(r: dict, source: str, page: str, name: str) -> str:
    """``td3lab bench-text``'s block: the text the bench printed when it wrote ``r`` (at ``source``), fenced, between
    the ``results:NAME`` markers, whose start names the command that writes it."""
    return "\n".join([
        f"<!-- results:{name}:start (td3lab bench-text {source} --readme {page} --name {name}) -->",
        "```text", BENCH_KINDS[bench_kind(r)][1](r), "```", f"<!-- results:{name}:end -->"])
