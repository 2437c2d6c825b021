"""``td3lab``: the tools around the run directories (status, report, compare, paper, enjoy, ship, bench; cli.py is
``td3lab-train``): parse, call one function, turn known errors into one line and an exit code (0 done, 2 bad input
or nothing to work on, 1 ship's refusals: a conflict, no run of that name).
"""

from __future__ import annotations

import sys
from pathlib import Path


def status_command(args) -> int:
    from td3lab.sweep import find_statuses, format_table

    rows = find_statuses(args.path)
    if not rows:
        print(f"td3lab status: no runs (no status.json) under {args.path}", file=sys.stderr)
        return 2
    print(format_table(rows, live=True))
    return 0


def _analysis(command: str, work, figures: bool = True) -> int:
    """Run an analysis command's ``work()``, with matplotlib drawing to files only where it draws ``figures`` (the
    analysis itself leaves matplotlib's state alone); a known analysis error (bad input, nothing to read) becomes
    one line and exit 2."""
    if figures:
        import matplotlib

        matplotlib.use("Agg")
    from td3lab.analysis.load import AnalysisError

    try:
        return work()
    except AnalysisError as e:
        print(f"td3lab {command}: {e}", file=sys.stderr)
        return 2


def report_command(args) -> int:
    def work() -> int:
        from td3lab.analysis.blocks import check_page, link_from, update_readme
        from td3lab.analysis.report import write_report

        if args.readme:
            check_page(args.readme, args.path.name)  # before the report is written: a bad page leaves no output
        report = write_report(args.path, args.out, include_running=args.include_running, last_n=args.final_evals,
                              last_frac=args.final_fraction, claims=args.claims)
        out = report.out
        for env_id, table in report.tables.items():
            print(f"{env_id}\n{table}", end="")
        for note in report.notes:
            print(f"note: {note}")
        if args.readme:
            from td3lab.analysis.blocks import update_rules
            from td3lab.analysis.claims import find_claims, rules
            from td3lab.analysis.horizon import reading_lines

            changed = update_readme(args.readme, args.path.name, (out / "summary.md").read_text(),
                                    runs_link=link_from(args.readme, out / "summary.md"))
            print(f"{args.readme}: the {args.path.name} table {'updated' if changed else 'already current'}")
            # The page's rules block (if it has one): how to read a verdict, then every shipped claims file's rules;
            # the blocks' pointers' target.
            changed = update_rules(args.readme, reading_lines() + [rules(c) for c in find_claims((), every=True)])
            if changed is not None:
                print(f"{args.readme}: the rules block {'updated' if changed else 'already current'}")
        print(f"report written to {out}/ (figures as .png/.pdf, summary.csv, summary_runs.csv, curves.csv, "
              "summary.md)")
        return 0

    return _analysis("report", work)


def compare_command(args) -> int:
    paths = {}
    for item in args.loops:
        label, sep, path = item.partition("=")
        if not sep or not label or not path:
            print(f"td3lab compare: {item!r} is not LABEL=PATH (e.g. per_step=results/ablation)", file=sys.stderr)
            return 2
        paths[label] = Path(path)

    def work() -> int:
        from td3lab.analysis.blocks import check_page, update_readme
        from td3lab.analysis.loops import write_loops

        for page, name in ((args.readme, args.out.name), (args.headline, "headline")):
            if page:
                check_page(page, name)  # before anything is written: a bad page leaves no output
        out, md = write_loops(paths, args.out, args.claims)
        if args.readme:
            changed = update_readme(args.readme, args.out.name, md, "td3lab compare --readme")
            print(f"{args.readme}: the {args.out.name} block {'updated' if changed else 'already current'}")
        if args.headline:
            changed = update_readme(args.headline, "headline", (out / "headline.md").read_text(),
                                    "td3lab compare --headline")
            print(f"{args.headline}: the headline block {'updated' if changed else 'already current'}")
        print(md, end="")
        print(f"written to {out}/ (loops.md, loops_eval.png/.pdf)")
        return 0

    return _analysis("compare", work)


def horizon_command(args) -> int:
    loops: dict[str, list[Path]] = {}
    for item in args.loops:
        label, sep, paths = item.partition("=")
        parts = [p for p in paths.split(",") if p]
        if not sep or not label or not parts or label in loops:
            why = f"loop {label!r} given twice" if label in loops else "not LABEL=PATH[,PATH...]"
            print(f"td3lab horizon: {item!r}: {why}; allowed: one LABEL=PATH[,PATH...] a loop, e.g. "
                  "per_step=results/ablation,results/ablation_1m", file=sys.stderr)
            return 2
        loops[label] = [Path(p) for p in parts]

    def work() -> int:
        from td3lab.analysis.blocks import check_page, update_readme
        from td3lab.analysis.horizon import BLOCK, write_horizon

        if args.readme:
            check_page(args.readme, BLOCK)  # before anything is written: a bad page leaves no output
        out, md = write_horizon(loops, args.out, args.claims)
        if args.readme:
            changed = update_readme(args.readme, BLOCK, md, "td3lab horizon --readme")
            print(f"{args.readme}: the {BLOCK} block {'updated' if changed else 'already current'}")
        print(md, end="")
        print(f"written to {out}/ (horizon.md, horizon.png/.pdf)")
        return 0

    return _analysis("horizon", work)


def saturation_command(args) -> int:
    import json

    from td3lab.analysis.blocks import check_page, replace_block
    from td3lab.analysis.load import AnalysisError
    from td3lab.enjoy import EnjoyError
    from td3lab.saturation import BLOCK, markdown, measure

    try:
        if args.readme:
            check_page(args.readme, BLOCK)  # before anything is measured or written: a bad page leaves no output
        rows = [measure(args.run_dir, c, args.episodes) for c in args.checkpoint or ["latest"]]
    except (EnjoyError, AnalysisError) as e:
        print(f"td3lab saturation: {e}", file=sys.stderr)
        return 2
    md = markdown(rows)
    if args.out:  # written once everything is measured: a bad checkpoint leaves no output
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "saturation.json").write_text(json.dumps({"run_dir": str(args.run_dir), "checkpoints": rows},
                                                             indent=1) + "\n")
        (args.out / "saturation.md").write_text(md)
    if args.readme:
        changed = replace_block(args.readme, BLOCK, f"<!-- results:{BLOCK}:start (td3lab saturation --readme) -->\n"
                                                    f"{md}<!-- results:{BLOCK}:end -->")
        print(f"{args.readme}: the {BLOCK} block {'updated' if changed else 'already current'}")
    print(md, end="")
    return 0


def paper_command(args) -> int:
    def work() -> int:
        from td3lab.analysis.paper import write_comparison

        out, md = write_comparison(args.path, args.reference, args.out, args.readme)
        print(md, end="")
        print(f"written to {out}/ (paper.md, paper.csv, paper_curves.png/.pdf)")
        return 0

    return _analysis("paper", work)


def enjoy_command(args) -> int:
    from td3lab.enjoy import EnjoyError, checkpoint_path, enjoy

    taken = checkpoint_path(args.run_dir, args.checkpoint)
    if taken.stem != Path(args.checkpoint).stem and taken.is_file():
        print(f"td3lab enjoy: no latest.pt in {args.run_dir / 'checkpoints'} (a shipped run keeps none): "
              f"playing {taken.name}")
    try:
        results = enjoy(args.run_dir, args.checkpoint, args.episodes, args.out, args.max_steps)
    except EnjoyError as e:
        print(f"td3lab enjoy: {e}", file=sys.stderr)
        return 2
    for i, (ret, length) in enumerate(results):
        print(f"episode {i}: return {ret:.1f}, length {length}")
    print(f"wrote {args.out}")
    return 0


def ship_command(args) -> int:
    from td3lab.ship import ship

    if not args.study.is_dir():
        print(f"td3lab ship: {args.study} is not a directory", file=sys.stderr)
        return 2
    dest = args.to or Path("results") / args.study.name
    result = ship(args.study, dest, set(args.actor or ["baseline"]), set(args.only) if args.only else None)
    if args.only and not result.lines and not result.conflicts:
        print(f"td3lab ship: no run named {', '.join(args.only)} under {args.study}", file=sys.stderr)
        return 1
    for line in result.lines:
        print(line)
    for line in result.conflicts:
        print(f"td3lab ship: not shipped: {line}", file=sys.stderr)
    if result.conflicts:
        print("td3lab ship: a shipped run is never replaced by one of another budget; ship those runs elsewhere "
              "(--to results/<study>_<budget> --only <name>)", file=sys.stderr)
        return 1
    return 0


def bench_command(args) -> int:
    from td3lab.bench.cli import bench_command as run

    return run(args)


def _bench_jsons(command: str, specs) -> list[dict] | None:
    """The bench JSONs ``specs`` names, each ``(path, kind, key)``: the JSON at ``path``, of ``kind``, must hold
    ``key``. At the first that does not, None, with the reason printed to stderr."""
    import json

    loaded = []
    for path, kind, key in specs:
        try:
            data = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError) as e:
            print(f"td3lab {command}: {path}: cannot be read as JSON ({e})", file=sys.stderr)
            return None
        if key not in data:
            print(f"td3lab {command}: {path} has no '{key}': not the JSON of {kind}", file=sys.stderr)
            return None
        loaded.append(data)
    return loaded


def _print_block(command: str, make_block, page: Path | None, name: str) -> int:
    """Print the generated block ``make_block()`` gives and, given a ``page``, put it between the page's
    ``results:NAME`` markers (a page ``check_page`` refuses: one line, exit 2, the page as it was)."""
    from td3lab.analysis.blocks import replace_block

    def work() -> int:
        block = make_block()
        print(block)
        if page:
            changed = replace_block(page, name, block)
            print(f"{page}: the {name} block {'updated' if changed else 'already current'}")
        return 0

    return _analysis(command, work, figures=False)


def speed_command(args) -> int:
    from td3lab.bench.report import speed_block

    loaded = _bench_jsons("speed", ((args.bench, "td3lab bench --json", "td3lab_steps_per_s"),
                                    (args.study, "td3lab bench --study --json", "protocols")))
    if loaded is None:
        return 2

    return _print_block("speed", lambda: speed_block(*loaded, [str(args.bench), str(args.study)]), args.readme,
                        "speed")


def speed_compare_command(args) -> int:
    from td3lab.bench.report import study_comparison

    if len(args.jsons) % 2:
        print(f"td3lab speed-compare: jsons: {len(args.jsons)} paths given; allowed: pairs (A1 B1 A2 B2 ...)",
              file=sys.stderr)
        return 2
    loaded = _bench_jsons("speed-compare", [(path, "td3lab bench --study --json", "protocols") for path in args.jsons])
    if loaded is None:
        return 2
    pairs = list(zip(loaded[::2], loaded[1::2], strict=True))
    if any(not set(a["protocols"]) & set(b["protocols"]) for a, b in pairs):
        print("td3lab speed-compare: a pair has no loop both of its benches timed", file=sys.stderr)
        return 2

    return _print_block("speed-compare", lambda: study_comparison(pairs, [str(p) for p in args.jsons],
                                                                  str(args.readme or "-"), args.name),
                        args.readme, args.name)


def bench_text_command(args) -> int:
    import json

    from td3lab.bench.report import BENCH_KINDS, bench_kind, text_block

    try:
        data = json.loads(args.json.read_text())
    except (OSError, json.JSONDecodeError) as e:
        print(f"td3lab bench-text: {args.json}: cannot be read as JSON ({e})", file=sys.stderr)
        return 2
    if not isinstance(data, dict) or bench_kind(data) is None:
        kinds = ", ".join(f"{kind} (its '{key}')" for key, (kind, _) in BENCH_KINDS.items())
        print(f"td3lab bench-text: {args.json} is not a bench's JSON; allowed: the JSON of {kinds}", file=sys.stderr)
        return 2

    try:
        block = text_block(data, str(args.json), str(args.readme or "-"), args.name)
    except (KeyError, TypeError, ValueError) as e:
        print(f"td3lab bench-text: {args.json}: incomplete as the JSON of {BENCH_KINDS[bench_kind(data)][0]} "
              f"({type(e).__name__}: {e})", file=sys.stderr)
        return 2

    return _print_block("bench-text", lambda: block, args.readme, args.name)


def build_parser():
    """``td3lab``'s argument parser: every subcommand and its options."""
    import argparse

    from td3lab.bench.study import add_study_arguments

    parser = argparse.ArgumentParser(prog="td3lab", description=main.__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("status", help="a table of every run under a directory, with steps/s and ETA")
    p.add_argument("path", type=Path, help="a run dir, a study (runs/<study>) or several studies")
    p.set_defaults(func=status_command)
    p = sub.add_parser("report", help="the study's figures, summary.csv and summary.md from its run dirs")
    p.add_argument("path", type=Path, help="a study (runs/<study>), a run dir or several studies")
    p.add_argument("--out", type=Path, help="output folder (default reports/<study>)")
    p.add_argument("--include-running", action="store_true",
                   help="also unfinished runs, every run cut at the largest step all of them reached")
    p.add_argument("--final-evals", type=int, default=10, help="evaluations a final score averages (at most)")
    p.add_argument("--final-fraction", type=float, default=0.2,
                   help="the final score never reaches back past this fraction of a run's last steps")
    p.add_argument("--readme", type=Path, help="also put the table into this markdown file (a README or a docs "
                                               "page), between its results:<study> markers")
    p.add_argument("--claims", type=Path, action="append",
                   help="a claims file, repeatable (default: those in sweeps/claims that list the runs' study)")
    p.set_defaults(func=report_command)
    p = sub.add_parser("compare", help="the seed study's claims and the evaluation curves under two training loops "
                                       "(or any studies of the same configurations), side by side")
    p.add_argument("loops", nargs="+", metavar="LABEL=PATH", help="a label and a study's runs, e.g. "
                                                                 "per_step=results/ablation")
    p.add_argument("--out", type=Path, required=True, help="output folder; its name names the README block")
    p.add_argument("--readme", type=Path, help="also put the table into this markdown file (a README or a docs "
                                               "page), between its results:<out's name> markers")
    p.add_argument("--headline", type=Path, help="also put the comparison in brief (headline.md: final score and "
                                                 "verdict a claim and loop) into this file, between its "
                                                 "results:headline markers")
    p.add_argument("--claims", type=Path, help="the claims file (default: the one in sweeps/claims that lists the "
                                               "first study's runs)")
    p.set_defaults(func=compare_command)
    p = sub.add_parser("horizon", help="the seed study's claims at its horizon: one row a check, one column a loop, "
                                       "each cell read from every study of that loop by fixed rules, and a figure "
                                       "per episode")
    p.add_argument("loops", nargs="+", metavar="LABEL=PATH[,PATH...]",
                   help="a loop and its studies, e.g. per_step=results/ablation,results/ablation_1m")
    p.add_argument("--out", type=Path, required=True, help="output folder (horizon.md, horizon.png/.pdf)")
    p.add_argument("--readme", type=Path, help="also put the table into this markdown file, between its "
                                               "results:horizon markers")
    p.add_argument("--claims", type=Path, help="the claims file (default: the one in sweeps/claims that lists "
                                               "every study given)")
    p.set_defaults(func=horizon_command)
    p = sub.add_parser("paper", help="td3lab's runs of the TD3 paper's MuJoCo tasks beside the paper's own learning "
                                     "curves: a table at 100k, 200k and 300k steps with a verdict, and a figure")
    p.add_argument("path", type=Path, help="a study of td3lab runs (e.g. results/td3_paper_tasks)")
    p.add_argument("--reference", type=Path, default=Path("results/td3_paper_reference/learning_curves.csv"),
                   help="the paper's curves: env, seed, step, eval_return (default: the copy in the repository)")
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument("--readme", type=Path, help="also put the table into this markdown file, between its "
                                               "results:td3_paper_curves markers")
    p.set_defaults(func=paper_command)
    p = sub.add_parser("enjoy", help="render a run's policy into an animated GIF (or MP4)")
    p.add_argument("run_dir", type=Path)
    p.add_argument("--checkpoint", default="latest", help="a file stem in checkpoints/: latest, actor_ep400, ...")
    p.add_argument("--episodes", type=int, default=3)
    p.add_argument("--max-steps", type=int, default=None, help="cut each episode after this many steps")
    p.add_argument("--out", type=Path, default=Path("walker.gif"))
    p.set_defaults(func=enjoy_command)
    p = sub.add_parser("saturation", help="how saturated a saved actor is, over the run's evaluation episodes: its "
                                          "actions at the bounds, each hidden layer's dead units, its pre-tanh "
                                          "outputs")
    p.add_argument("run_dir", type=Path)
    p.add_argument("--checkpoint", action="append", help="a file stem in checkpoints/ (repeatable; default latest)")
    p.add_argument("--episodes", type=int, help="evaluation episodes (default: the run's train.eval_episodes)")
    p.add_argument("--out", type=Path, help="also write saturation.json and saturation.md into this folder")
    p.add_argument("--readme", type=Path, help="also put the table into this markdown file, between its "
                                               "results:saturation markers")
    p.set_defaults(func=saturation_command)
    p = sub.add_parser("ship", help="copy a study's completed runs into results/ (CSVs, config, provenance)")
    p.add_argument("study", type=Path, help="a study's runs, e.g. runs/ablation")
    p.add_argument("--to", type=Path, help="destination (default results/<study name>)")
    p.add_argument("--actor", action="append", help="configurations whose final actor ships too (default: baseline)")
    p.add_argument("--only", action="append", help="ship only the runs of this name (repeatable)")
    p.set_defaults(func=ship_command)
    p = sub.add_parser("bench", help="training speed on this machine: roofline, update, end to end vs SB3, two runs")
    p.add_argument("--quick", action="store_true", help="CI-sized: short timings, figures only indicative")
    p.add_argument("--repeats", type=int, default=3,
                   help="alternating td3lab/SB3 default/SB3 flushed/pair measurements (median)")
    p.add_argument("--threads", type=int, default=1, help="torch threads of every process measured")
    p.add_argument("--prefill", type=int, default=300_000,
                   help="rows already in the replay buffer of every run measured (a real run's state)")
    p.add_argument("--run-dir", type=Path, action="append",
                   help="a real run to compare: its steps/s between evaluations past 100k steps (repeatable)")
    p.add_argument("--envs", help="instead: the cost a step of real runs on these env configs, comma-separated, "
                                  "the first the reference (e.g. bipedal_walker,half_cheetah,hopper,walker2d,ant)")
    p.add_argument("--env-steps", type=int, default=5000, help="with --envs: steps a run past its warm-up")
    add_study_arguments(p)
    p.add_argument("--json", type=Path, help="also write the results here")
    p.set_defaults(func=bench_command)
    p = sub.add_parser("speed", help="the README's speed figures from a bench's JSON and a study-mode bench's JSON")
    p.add_argument("bench", type=Path, help="the JSON of td3lab bench --json (e.g. results/bench/<date>_<cpu>.json)")
    p.add_argument("study", type=Path, help="the JSON of td3lab bench --study --json")
    p.add_argument("--readme", type=Path, help="also put the figures into this markdown file, between its "
                                               "results:speed markers")
    p.set_defaults(func=speed_command)
    p = sub.add_parser("speed-compare", help="study-mode benches side by side, two by two (A / B a loop), as a "
                                             "markdown table")
    p.add_argument("jsons", type=Path, nargs="+", help="JSONs of td3lab bench --study --json in pairs: A1 B1 A2 B2 ...")
    p.add_argument("--name", default="speed-compare", help="the block's name: its results:NAME markers")
    p.add_argument("--readme", type=Path, help="also put the table into this markdown file, between its "
                                               "results:NAME markers")
    p.set_defaults(func=speed_compare_command)
    p = sub.add_parser("bench-text", help="the text a bench printed, again from its JSON (td3lab bench --json, "
                                          "--study or --envs), as a fenced markdown block")
    p.add_argument("json", type=Path, help="a bench's JSON, e.g. results/bench/<date>_<cpu>.json")
    p.add_argument("--name", default="bench-text", help="the block's name: its results:NAME markers")
    p.add_argument("--readme", type=Path, help="also put the block into this markdown file, between its "
                                               "results:NAME markers")
    p.set_defaults(func=bench_text_command)
    return parser


def main(argv: list[str] | None = None) -> None:
    """``td3lab``: tools around the run directories (``td3lab-train`` trains)."""
    args = build_parser().parse_args(argv)
    raise SystemExit(args.func(args))
