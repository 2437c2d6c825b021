"""Thin entry points: parse, call one function, turn known errors into one line and an exit code.

Exit codes: 0 done (or already completed), 1 the run failed (a non-finite loss,
a crash), 2 bad input (a config value, an override, an unknown group option),
130 interrupted.
"""

from __future__ import annotations

import os
import re
import sys
import traceback
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from hydra.errors import HydraException
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from td3lab import schema
from td3lab.config import ConfigError, check_keys, keys_allowed, register_configs
from td3lab.paths import CONF_DIR, SWEEPS_DIR
from td3lab.rundir import DamagedFile, NoLoadableCheckpoint, RunDir, RunDirBusy, io_error_message
from td3lab.sweep import record_job, register_sweeps
from td3lab.text import num as _num


def _hydra_files(cfg: DictConfig) -> dict[str, str]:
    hc = HydraConfig.get()
    return {
        "config.yaml": OmegaConf.to_yaml(cfg),
        "hydra.yaml": OmegaConf.to_yaml({"hydra": hc}),
        "overrides.yaml": OmegaConf.to_yaml(hc.overrides.task),
    }


def _remove_if_empty(path: Path, stop: Path | None = None) -> None:
    """Remove ``path`` and then each parent while it is empty, never ``stop`` (the launch's cwd) or above it:
    the folders Hydra made for a launch that was refused (runs/<study>/<name>/seed_<k>)."""
    stop = (stop or Path.cwd()).resolve()
    path = path.resolve()
    while path != stop and stop in path.parents:
        try:
            path.rmdir()
        except OSError:
            return
        path = path.parent


def _with_status(record: dict, run_dir: Path, error: str) -> dict:
    """A sweep's record of a run that ended early: what its status.json says (where it has one), and the error."""
    return {**record, **(RunDir(run_dir).read_status() or {}), "error": error}


def _train_one(cfg: DictConfig, run_dir: Path) -> tuple[int, dict]:
    """Train one run; return its exit code and the record a sweep's table shows."""
    from td3lab import train
    from td3lab.losses import TrainingDiverged
    from td3lab.signals import Stopped

    record = {"name": cfg.get("name"), "seed": cfg.get("seed"), "run_dir": str(run_dir), "state": schema.FAILED,
              "global_step": 0, "total_steps": cfg.train.total_steps,
              "overrides": HydraConfig.get().job.override_dirname if HydraConfig.initialized() else ""}
    try:
        check_keys(OmegaConf.to_container(cfg, resolve=False))
        status, already = train.run(OmegaConf.to_object(cfg), run_dir, _hydra_files(cfg))
    except RunDirBusy as e:
        print(f"td3lab-train: {e}", file=sys.stderr)
        return 2, {**record, "state": "held elsewhere", "error": str(e)}
    except Stopped as e:
        print(f"td3lab-train: {run_dir}: {e}", file=sys.stderr, flush=True)
        e.hand_over()
        return 128 + e.signum, _with_status(record, run_dir, str(e))
    except DamagedFile as e:
        print(f"td3lab-train: {e}", file=sys.stderr)
        return 1, {**record, "error": str(e)}
    except NoLoadableCheckpoint as e:
        print(f"td3lab-train: run failed in {run_dir}: {e}", file=sys.stderr)
        return 1, _with_status(record, run_dir, str(e))
    except OSError as e:
        message = io_error_message(e, run_dir)
        print(f"td3lab-train: {message}", file=sys.stderr)
        return 1, _with_status(record, run_dir, message)
    except (ConfigError, OmegaConfBaseException) as e:
        print(f"td3lab-train: config error: {e}", file=sys.stderr)
        _remove_if_empty(run_dir)  # Hydra made it for this launch; leave nothing behind
        return 2, {**record, "error": f"config error: {e}"}
    except TrainingDiverged as e:
        print(f"td3lab-train: run failed in {run_dir}: {e}", file=sys.stderr)
        return 1, _with_status(record, run_dir, str(e))
    except KeyboardInterrupt:
        print(f"td3lab-train: interrupted; run the same command to resume {run_dir}", file=sys.stderr)
        raise SystemExit(130) from None
    except Exception as e:
        traceback.print_exc()
        recorded = (RunDir(run_dir).read_status() or {}).get("error")  # said only where it is true
        where = "status.json has the error" if recorded else "the traceback above is all there is"
        print(f"td3lab-train: run failed in {run_dir} ({where})", file=sys.stderr)
        return 1, _with_status(record, run_dir, f"{type(e).__name__}: {e}")

    state = "already completed" if already else status["state"]
    print(f"td3lab-train: {run_dir}: {state} at step {status['global_step']}, "
          f"{status['episodes']} episodes, last eval {_num(status['last_eval'])}, "
          f"best eval {_num(status['best_eval'])}, {status['wall_s']:.0f} s", flush=True)
    return 0, {**record, **status, "run_dir": str(run_dir), "overrides": record["overrides"]}


def _train_task(cfg: DictConfig) -> float | None:
    """One run; returns its final score (None unless it completed), which Hydra's tuning sweepers optimise."""
    hc = HydraConfig.get()
    run_dir = Path(hc.runtime.output_dir)
    code, record = _train_one(cfg, run_dir)
    if hc.mode == RunMode.MULTIRUN:
        # One failing run must not stop the others: the sweep's end reports it.
        record_job(hc.sweep.dir, hc.job.num, record)
    elif code:
        raise SystemExit(code)
    from td3lab.analysis.stats import final_score_of

    return final_score_of(run_dir)


def _one_line(ex: BaseException) -> str:
    """Hydra's multi-line composition errors, condensed to the lines that name the key and the options."""
    noise = ("full_key:", "reference_type", "object_type", "Config search path", "provider=",
             "Set the environment variable", "To append to your config use")  # '+' refuses unknown keys too
    parts: list[str] = []
    for e in (ex, ex.__cause__):
        for line in str(e or "").splitlines():
            line = line.strip()
            if line and not line.startswith(noise) and line not in parts:
                parts.append(line)
    text = "; ".join(parts)
    unknown = re.search(r"Could not override '([\w.]+)'", text)
    if unknown and "not in" in text:  # a misspelt key: say what its section has
        text += f"; {keys_allowed(unknown.group(1))}"
    return text.replace(":;", ":").replace(".;", ";")


def train_main() -> None:
    """``td3lab-train``: the Hydra app over conf/."""
    if not CONF_DIR.is_dir():
        print(f"td3lab-train: no config directory at {CONF_DIR} (reinstall td3lab: pip install . or -e .)",
              file=sys.stderr)
        raise SystemExit(2)
    register_configs()
    register_sweeps(SWEEPS_DIR)
    app = hydra.main(version_base="1.3", config_path=str(CONF_DIR), config_name="config")(_train_task)
    user_wants_trace = bool(os.environ.get("HYDRA_FULL_ERROR"))
    # Let Hydra's composition errors reach us as exceptions, to print them as one line.
    os.environ["HYDRA_FULL_ERROR"] = "1"
    try:
        app()
    except HydraException as ex:
        if user_wants_trace:
            raise
        print(f"td3lab-train: config error: {_one_line(ex)}", file=sys.stderr)
        raise SystemExit(2) from None
    except OSError as ex:  # Hydra's own mkdir of the run dir, before td3lab runs
        if user_wants_trace:
            raise
        print(f"td3lab-train: cannot create the run dir: {io_error_message(ex, Path(ex.filename or '.'))}",
              file=sys.stderr)
        raise SystemExit(1) from None


def status_command(args) -> int:
    from td3lab.sweep import find_statuses, format_table

    rows = find_statuses(args.path)
    if not rows:
        print(f"td3lab status: no runs (no status.json) under {args.path}", file=sys.stderr)
        return 2
    print(format_table(rows, live=True))
    return 0


def report_command(args) -> int:
    import matplotlib

    matplotlib.use("Agg")  # files only; the analysis itself leaves matplotlib's state alone
    from td3lab.analysis.load import AnalysisError
    from td3lab.analysis.report import write_report

    try:
        report = write_report(args.path, args.out, include_running=args.include_running, last_n=args.final_evals,
                              last_frac=args.final_fraction, claims=args.claims)
    except AnalysisError as e:
        print(f"td3lab report: {e}", file=sys.stderr)
        return 2
    out = report.out
    for env_id, table in report.tables.items():
        print(f"{env_id}\n{table}", end="")
    for note in report.notes:
        print(f"note: {note}")
    if args.readme:
        from td3lab.analysis.blocks import update_readme

        try:
            changed = update_readme(args.readme, args.path.name, (out / "summary.md").read_text())
        except AnalysisError as e:
            print(f"td3lab report: {e}", file=sys.stderr)
            return 2
        print(f"{args.readme}: the {args.path.name} table {'updated' if changed else 'already current'}")
    print(f"report written to {out}/ (figures as .png/.pdf, summary.csv, summary_runs.csv, curves.csv, summary.md)")
    return 0


def compare_command(args) -> int:
    import matplotlib

    matplotlib.use("Agg")
    from td3lab.analysis.blocks import update_readme
    from td3lab.analysis.load import AnalysisError
    from td3lab.analysis.loops import write_loops

    paths = {}
    for item in args.loops:
        label, sep, path = item.partition("=")
        if not sep or not label or not path:
            print(f"td3lab compare: {item!r} is not LABEL=PATH (e.g. per_step=results/ablation)", file=sys.stderr)
            return 2
        paths[label] = Path(path)
    try:
        out, md = write_loops(paths, args.out, args.claims)
        if args.readme:
            changed = update_readme(args.readme, args.out.name, md)
            print(f"{args.readme}: the {args.out.name} block {'updated' if changed else 'already current'}")
        if args.headline:
            changed = update_readme(args.headline, "headline", (out / "headline.md").read_text())
            print(f"{args.headline}: the headline block {'updated' if changed else 'already current'}")
    except AnalysisError as e:
        print(f"td3lab compare: {e}", file=sys.stderr)
        return 2
    print(md, end="")
    print(f"written to {out}/ (loops.md, loops_eval.png/.pdf)")
    return 0


def paper_command(args) -> int:
    import matplotlib

    matplotlib.use("Agg")
    from td3lab.analysis.load import AnalysisError
    from td3lab.analysis.paper import write_comparison

    try:
        out, md = write_comparison(args.path, args.reference, args.out, args.readme)
    except AnalysisError as e:
        print(f"td3lab paper: {e}", file=sys.stderr)
        return 2
    print(md, end="")
    print(f"written to {out}/ (paper.md, paper.csv, paper_curves.png/.pdf)")
    return 0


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
    return parser


def main(argv: list[str] | None = None) -> None:
    """``td3lab``: tools around the run directories (``td3lab-train`` trains)."""
    args = build_parser().parse_args(argv)
    raise SystemExit(args.func(args))
