"""The report's tables and captions (td3lab.analysis.tables, td3lab.analysis.captions) on studies written by hand:
small n said plainly (no IQM column that repeats the mean), the CPU kinds a study's runs come from, and where they
are named; what the report (td3lab.analysis.report) writes of two envs, of another env than the claims', of the
runs' provenance and of the claims a study answers; td3lab report's final-score window and its error on nothing."""

from __future__ import annotations

import json
import subprocess

import pandas as pd
import pytest
from helpers import REPO, fake_run, report_of, td3lab

from td3lab.analysis import load_runs
from td3lab.analysis.captions import caption, cpu_kinds
from td3lab.analysis.figures import figures
from td3lab.analysis.report import build
from td3lab.analysis.stats import summarize
from td3lab.analysis.tables import markdown_table

SEED_CLAIMS = REPO / "sweeps" / "claims" / "seed_study.yaml"



def _study(tmp_path, n_base: int, n_other: int, cpus=None):
    for seed in range(n_base):
        fake_run(tmp_path, "baseline", seed, evals=[(600, -300.0 + seed), (1200, -250.0 + 10 * seed)])
    for seed in range(n_other):
        fake_run(tmp_path, "quick", seed, evals=[(600, -200.0), (1200, -180.0 - 5 * seed)], tau=0.01)
    for (name, seed), cpu in (cpus or {}).items():
        (tmp_path / name / f"seed_{seed}" / "provenance.json").write_text(json.dumps(
            {"launches": [{"commit": "abcdef0123", "dirty": False, "cpu": cpu, "cores": 2, "torch": "2.13.0",
                           "gymnasium": "1.4.0", "from_step": 0}]}))
    return summarize(load_runs(tmp_path), n_boot=50)


def _header(md: str) -> list[str]:
    return [c.strip() for c in md.splitlines()[0].strip("|").split("|")]


def test_at_three_runs_a_cell_the_table_gives_the_mean_and_no_iqm_column(tmp_path):
    summary, table = _study(tmp_path, 3, 3)
    md = markdown_table(summary, study_measures=False)
    head = _header(md)
    assert "final score IQM [95% CI]" not in head
    assert head[2:4] == ["mean [95% CI]", "mean - baseline [95% CI]"]
    # quick's final scores: -180, -185, -190 (the last evaluation alone is in the last 20% of 1,200 steps).
    row = next(line for line in md.splitlines() if line.startswith("| quick "))
    assert row.split(" | ")[2].startswith("-185.0 [")  # the mean of -180, -185, -190
    lines = caption(summary, table.assign(included=True), 50)
    assert any(line.startswith("Below 4 runs a cell the IQM (a 25% trimmed mean) trims no run and is the mean")
               for line in lines)


def test_from_four_runs_a_cell_the_iqm_column_is_back_and_a_smaller_cell_says_it_is_the_mean(tmp_path):
    summary, _ = _study(tmp_path, 4, 3)
    md = markdown_table(summary, study_measures=False)
    head = _header(md)
    assert head[2:5] == ["final score IQM [95% CI]", "mean [95% CI]", "IQM - baseline [95% CI]"]
    base = next(line for line in md.splitlines() if line.startswith("| baseline ")).split(" | ")
    quick = next(line for line in md.splitlines() if line.startswith("| quick ")).split(" | ")
    # The baseline's four final scores -250, -240, -230, -220: IQM of the middle two -235, the mean -235 too.
    assert base[2].startswith("-235.0 [") and quick[2] == "= mean (n = 3)"


def test_at_five_runs_the_iqm_trims_and_differs_from_the_mean(tmp_path):
    summary, _ = _study(tmp_path, 4, 5)
    fake_run(tmp_path, "baseline", 4, evals=[(600, -300.0), (1200, 250.0)])  # one far above the others
    summary, _ = summarize(load_runs(tmp_path), n_boot=50)
    s = summary.set_index("configuration")
    # The baseline's five final scores -250, -240, -230, -220 and 250: the IQM drops -250 and 250 and is -230; the
    # mean is -138.
    assert s.loc["baseline", "iqm"] == pytest.approx(-230.0) and s.loc["baseline", "mean"] == pytest.approx(-138.0)
    md = markdown_table(summary, study_measures=False)
    assert "final score IQM [95% CI]" in _header(md)
    base = next(line for line in md.splitlines() if line.startswith("| baseline ")).split(" | ")
    assert base[2].startswith("-230.0 [") and base[3].startswith("-138.0 [")


def test_a_study_from_two_cpu_kinds_names_the_kind_of_each_cells_runs(tmp_path):
    cpus = {("baseline", 0): "AMD EPYC", ("baseline", 1): "AMD EPYC", ("quick", 0): "Intel Xeon",
            ("quick", 1): "AMD EPYC"}
    summary, table = _study(tmp_path, 2, 2, cpus)
    line = cpu_kinds(table.assign(included=True))
    assert line.startswith("Runs by CPU kind (AMD EPYC (2 cores): baseline 2, quick 1; Intel Xeon (2 cores): quick 1)")
    assert "the same seed on two kinds is two independent draws" in line
    assert line in caption(summary, table.assign(included=True), 50)


def test_a_study_from_one_cpu_kind_adds_no_line(tmp_path):
    cpus = {(name, seed): "AMD EPYC" for name in ("baseline", "quick") for seed in (0, 1)}
    summary, table = _study(tmp_path, 2, 2, cpus)
    assert cpu_kinds(table.assign(included=True)) is None
    assert any("on AMD EPYC (2 cores)" in line for line in caption(summary, table.assign(included=True), 50))


def test_the_analysis_reads_and_reports_a_study_without_torch_gymnasium_or_hydra(tmp_path):
    """As docs/troubleshooting.md says: a laptop with the analysis's libraries alone reads a study and writes its
    report (torch, gymnasium and hydra made unimportable here)."""
    import sys

    from helpers import REPO

    code = f"""
import importlib.abc, sys
class Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path, target=None):
        if name.split('.')[0] in ('torch', 'gymnasium', 'hydra'):
            raise ModuleNotFoundError(name)
sys.meta_path.insert(0, Block())
from td3lab.analysis.report import write_report
summary = write_report({str(REPO / 'results' / 'ablation_1m')!r}, {str(tmp_path / 'r')!r}, n_boot=50).summary
print(int(summary['n'].sum()), sorted(m for m in sys.modules if m.split('.')[0] in ('torch', 'gymnasium', 'hydra')))
"""
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    assert result.stdout.split()[0] == "3" and result.stdout.strip().endswith("[]")
    assert (tmp_path / "r" / "summary.md").is_file() and (tmp_path / "r" / "eval_returns.png").is_file()


def test_the_control_of_a_never_is_the_baseline_of_the_same_budget(tmp_path):
    """Two baselines (1,200 and 2,400 steps) beside small_tau at 1,200: its never is read against the 1,200-step
    baseline, which rose above 0 by the horizon, not against the other or none."""
    from helpers import REPO

    from td3lab.analysis.captions import claim_lines
    from td3lab.analysis.claims import read_claims

    env = "BipedalWalker-v3"
    for seed in range(3):
        fake_run(tmp_path, "baseline", seed, env=env, evals=[(600, -50.0), (1200, 10.0)], episodes=900)
        fake_run(tmp_path, "baseline", seed, env=env, evals=[(600, -50.0), (2400, -20.0)], total=2400,
                 episodes=900, sub="long")
        fake_run(tmp_path, "small_tau", seed, env=env, evals=[(600, -90.0), (1200, -80.0)], episodes=900)
    runs = load_runs(tmp_path)
    summary, table = summarize(runs, n_boot=50)
    seed = read_claims(REPO / "sweeps" / "claims" / "seed_study.yaml")
    line = claim_lines(summary, table, runs.evals, seed, episodes=runs.episodes)["small_tau"]
    assert "control baseline: 3 of 3 evaluated >= 0 by episode 850" in line  # the long one: 0 of 3
    assert "**evaluations: confirmed," in line


def test_two_envs_are_never_pooled(tmp_path):
    root = tmp_path / "s"
    fake_run(root, "baseline", 0, evals=[(1200, 62.5)])
    fake_run(root, "baseline", 1, evals=[(1200, 61.7)])
    fake_run(root / "w", "baseline", 0, evals=[(1200, -100.0)], env="BipedalWalker-v3")
    summary, runs, curves, out = report_of(root, tmp_path, figures=True)
    s = summary.set_index("env_id")
    assert s.loc["Pendulum-v1", "n"] == 2 and s.loc["Pendulum-v1", "iqm"] == pytest.approx(62.1)
    assert s.loc["BipedalWalker-v3", "n"] == 1 and s.loc["BipedalWalker-v3", "iqm"] == -100.0
    assert set(summary["configuration"]) == {"baseline"}  # the same label, in two sections
    md = (out / "summary.md").read_text()
    assert "## Pendulum-v1" in md and "## BipedalWalker-v3" in md
    assert (out / "eval_returns_Pendulum-v1.png").exists() and (out / "eval_returns_BipedalWalker-v3.png").exists()
    assert set(curves["env_id"]) == {"Pendulum-v1", "BipedalWalker-v3"}


def test_another_envs_table_leaves_out_the_seed_studys_measures_and_claims(tmp_path):
    """On Pendulum every return is below 0: 'eval >= 0', dips of 100 and the BipedalWalker claims say nothing."""
    root = tmp_path / "s"
    for seed in (0, 1):
        fake_run(root, "baseline", seed, evals=[(400, -900.0), (1200, -150.0 - seed)])
    _, _, _, out = report_of(root, tmp_path)
    body = (out / "summary.md").read_text().split("### Columns")[0]
    assert "| baseline | 2 |" in body and "eval >= solved" in body
    assert "eval >= 0" not in body and "dips" not in body and "The study's claims" not in body


def test_report_names_the_commits_cpu_and_versions_its_runs_came_from(tmp_path):
    root = tmp_path / "s"

    def launch(commit, dirty=False, cpu="Some CPU"):
        return {"commit": commit, "dirty": dirty, "cpu": cpu, "cores": 2, "torch": "2.13.0+cpu",
                "gymnasium": "1.4.0"}

    for seed, launches, wall in [(0, [launch("a" * 40), launch("b" * 40)], 600.0),
                                 (1, [launch("b" * 40), launch("c" * 40, dirty=True)], 1800.0)]:
        d = fake_run(root, "baseline", seed, evals=[(1200, 60.0 + seed)])
        (d / "provenance.json").write_text(json.dumps({"launches": launches}))
        status = json.loads((d / "status.json").read_text())
        (d / "status.json").write_text(json.dumps({**status, "wall_s": wall}))
    fake_run(root, "small_tau", 0, evals=[(1200, 10.0)])  # made before provenance was recorded
    broken = fake_run(root, "small_tau", 1, evals=[(1200, 12.0)])
    (broken / "provenance.json").write_text(json.dumps({"launches": None}))  # unreadable: as if none
    _, runs, _, out = report_of(root, tmp_path)
    commits = runs.set_index(["configuration", "seed"])["commits"]
    assert commits[("baseline", 0)] == "aaaaaaa, bbbbbbb"
    assert commits[("baseline", 1)] == "bbbbbbb, ccccccc+dirty"
    assert pd.isna(commits[("small_tau", 0)]) and pd.isna(commits[("small_tau", 1)])
    md = (out / "summary.md").read_text()
    assert ("Made by td3lab commits aaaaaaa, bbbbbbb, ccccccc+dirty on Some CPU (2 cores), torch 2.13.0+cpu, "
            "gymnasium 1.4.0; wall time a run 10-30 min (median 20); CPU time not recorded (runs predate it); "
            "2 of 4 runs record no provenance") in md
    # (Pendulum: the per-seed table leaves out the seed study's first eval >= 0 and dips.)
    assert "| baseline | 1 | completed | 61.0 (1, 1,200-1,200) | 4.0 | bbbbbbb, ccccccc+dirty |" in md
    assert "| small_tau | 0 | completed | 10.0 (1, 1,200-1,200) | 4.0 | - |" in md

    figs = figures(*build(root, n_boot=100))
    footers = {stem: " ".join(fig._supxlabel.get_text().split()) for stem, fig in figs.items()}  # wrapped at 8 pt
    import matplotlib.pyplot as plt

    for fig in figs.values():
        plt.close(fig)
    assert set(footers.values()) == {"runs made by td3lab aaaaaaa, bbbbbbb, ccccccc+dirty on Some CPU (2 cores), "
                                     "torch 2.13.0+cpu; 2 of 4 runs without provenance"}
    assert {"eval_returns", "training_returns", "final_scores"} <= set(footers)


def _made_by(*runs: dict) -> str:
    from td3lab.analysis.captions import made_by

    base = {"commits": "aaaaaaa", "cpu": "Some CPU (2 cores)", "torch": "2.13.0", "gymnasium": "1.4.0"}
    return made_by(pd.DataFrame([{**base, **r} for r in runs])).split("gymnasium 1.4.0; ")[1]


def test_made_by_puts_the_cpu_time_beside_the_wall_time_and_says_where_runs_lack_it():
    """Wall time counts a run stopped (SIGSTOP) or sharing its cores; CPU time (every launch's, summed) does not.
    Runs made before it was recorded predate it; a run with a launch that did not end where td3lab could catch it
    (SIGKILL, or still running) has no total either."""
    end = " (each run's provenance.json records every launch)."
    assert _made_by({"wall_s": 600.0, "cpu_s": 300.0, "cpu_gap": ""},
                    {"wall_s": 1800.0, "cpu_s": 1500.0, "cpu_gap": ""},
                    {"wall_s": 1200.0, "cpu_s": 540.0, "cpu_gap": ""}) == \
        "wall time a run 10-30 min (median 20); CPU time a run 5-25 min (median 9)" + end
    assert _made_by({"wall_s": 600.0}, {"wall_s": 1800.0}) == \
        "wall time a run 10-30 min (median 20); CPU time not recorded (runs predate it)" + end  # no such columns
    assert _made_by({"wall_s": 600.0, "cpu_s": None, "cpu_gap": "predates"},
                    {"wall_s": 1800.0, "cpu_s": None, "cpu_gap": "predates"}) == \
        "wall time a run 10-30 min (median 20); CPU time not recorded (runs predate it)" + end
    assert _made_by({"wall_s": 600.0, "cpu_s": None, "cpu_gap": "unfinished"}) == \
        "wall time a run 10-10 min (median 10); CPU time not recorded (each run has a launch killed or still " \
        "running)" + end
    assert _made_by({"wall_s": 600.0, "cpu_s": None, "cpu_gap": "predates"},
                    {"wall_s": 1800.0, "cpu_s": 1500.0, "cpu_gap": ""}) == \
        "wall time a run 10-30 min (median 20); CPU time a run 25-25 min (median 25) for the 1 of 2 runs that " \
        "record it (1 predates it)" + end
    assert _made_by({"wall_s": 600.0, "cpu_s": None, "cpu_gap": "predates"},
                    {"wall_s": 900.0, "cpu_s": None, "cpu_gap": "predates"},
                    {"wall_s": 1200.0, "cpu_s": None, "cpu_gap": "unfinished"},
                    {"wall_s": 1800.0, "cpu_s": 1200.0, "cpu_gap": ""}) == \
        "wall time a run 10-30 min (median 18); CPU time a run 20-20 min (median 20) for the 1 of 4 runs that " \
        "record it (2 predate it, 1 has a launch killed or still running)" + end


def test_the_report_sums_each_runs_launches_cpu_seconds(tmp_path):
    """provenance.json as training writes it: a run whose two launches both ended (a stop, then the completion),
    one whose second launch was SIGKILLed (threads recorded, no cpu_s), one made before either was recorded."""
    root = tmp_path / "s"

    def launch(**more):
        return {"commit": "a" * 40, "dirty": False, "cpu": "Some CPU", "cores": 2, "torch": "2.13.0+cpu",
                "gymnasium": "1.4.0", **more}

    for seed, launches in [(0, [launch(threads=1, cpu_s=400.0), launch(threads=1, cpu_s=500.0)]),
                           (1, [launch(threads=1, cpu_s=300.0), launch(threads=1)]),
                           (2, [launch()])]:
        d = fake_run(root, "baseline", seed, evals=[(1200, 60.0 + seed)])
        (d / "provenance.json").write_text(json.dumps({"launches": launches}))
        status = json.loads((d / "status.json").read_text())
        (d / "status.json").write_text(json.dumps({**status, "wall_s": 1200.0}))
    _, runs, _, out = report_of(root, tmp_path)
    cpu = runs.set_index("seed")
    assert cpu.at[0, "cpu_s"] == 900.0 and pd.isna(cpu.at[1, "cpu_s"]) and pd.isna(cpu.at[2, "cpu_s"])
    assert cpu["cpu_gap"].fillna("").tolist() == ["", "unfinished", "predates"]
    assert ("wall time a run 20-20 min (median 20); CPU time a run 15-15 min (median 15) for the 1 of 3 runs that "
            "record it (1 predates it, 1 has a launch killed or still running)") in (out / "summary.md").read_text()

def test_the_claims_answered_are_those_of_the_configurations_run_or_swept(tmp_path):
    """A study of the baseline alone (Stage 2) answers the baseline's claim, computed, and none of the ablations';
    an ablation its sweep lists but that has no completed run yet is named as such."""
    root = tmp_path / "s"
    walker = "BipedalWalker-v3"  # the claims are the seed study's, on its env
    fake_run(root, "baseline", 0, evals=[(600, -20.0), (1200, 62.5)], env=walker)
    fake_run(root, "baseline", 1, evals=[(600, 10.0), (1200, 301.0)], env=walker)
    (root / "multirun.yaml").write_text("hydra:\n  sweeper:\n    params:\n      ablation: baseline\n")
    out = report_of(root, tmp_path, claims=SEED_CLAIMS)[3]
    md = (out / "summary.md").read_text()
    section = md.split("### The study's claims")[1].split("### Columns")[0]
    claims = [ln for ln in section.splitlines() if ln.startswith("- ")]
    # Seed 0's final evaluation is 62.5 >= the solve threshold of 50, seed 1's 301 (each its only episode, so its
    # min too): both reached it, at the evaluations' episode 1; the training returns (-99..-94) never average 50 over
    # the 2-episode window, in 6 episodes of 850. Every episode is cut by the time limit below 0: all stand.
    assert claims == ["- **baseline** (the study: 301.9 average test score by episode ~850, every test episode "
                      "above 300): **average test score: confirmed, every test episode: confirmed, training "
                      "average: inconclusive at this budget** (2 of 2 evaluated >= 50 by episode 850; episodes run "
                      "6; 2 of 2 had every evaluation episode >= 50 by episode 850; 0 of 2 reached a 2-episode "
                      "training average of 50 by episode 850; mean 181.8 [62.5, 301.0]; n=2); 2 of 2 evaluated >= 50; "
                      "dips 0.0 a run; 0 of 2 seeds walk to the end in their last 20% of episodes. seed 0: first "
                      "eval >= 0 at 1.2k, final 62.5, 0 dips, walks 0%, falls 0%, stands 100%, times out 0%; seed 1: "
                      "first eval >= 0 at 0.6k, final 301.0, 0 dips, walks 0%, falls 0%, stands 100%, times out 0%."]
    (root / "multirun.yaml").write_text("hydra:\n  sweeper:\n    params:\n      ablation: baseline,small_tau\n")
    md = (report_of(root, tmp_path, claims=SEED_CLAIMS)[3] / "summary.md").read_text()
    assert "- **small_tau** (the study: never rises above 0): no completed run yet.\n" in md
    assert "- **no_target_noise**" not in md  # neither run nor swept: only named as not run
    assert ("\nNot run here: no_target_noise, no_exploration_noise, policy_delay_1, policy_delay_3 (claims of "
            "seed_study.yaml).\n") in md
    # With a run, an ablation's line sets it beside the baseline (P(> baseline), the baseline's dips); the
    # baseline's own line does not compare it with itself.
    fake_run(root, "small_tau", 0, evals=[(600, 5.0), (1200, 120.0)], env=walker, tau=0.0005)
    md = (report_of(root, tmp_path, claims=SEED_CLAIMS)[3] / "summary.md").read_text()
    small = next(ln for ln in md.splitlines() if ln.startswith("- **small_tau**"))
    assert "; P(> baseline) 0.50; dips 0.0 a run (baseline 0.0); " in small
    base = next(ln for ln in md.splitlines() if ln.startswith("- **baseline**"))
    assert "P(> baseline)" not in base and "; dips 0.0 a run; " in base


def test_the_final_score_window_is_configurable(tmp_path):
    root = tmp_path / "s"
    fake_run(root, "baseline", 0, evals=[(s, float(s)) for s in range(100, 1201, 100)])  # 12 evaluations
    out = tmp_path / "r"
    result = td3lab("report", str(root), "--out", str(out), "--final-evals", "3", "--final-fraction", "0.5")
    assert result.returncode == 0, result.stderr
    r = pd.read_csv(out / "summary_runs.csv").iloc[0]
    assert r["final_evals"] == 3 and r["final_score"] == 1100.0  # 1000, 1100, 1200
    assert "last <=3 evaluations within its last 50% of steps" in (out / "summary.md").read_text()


def test_report_on_nothing(tmp_path):
    empty = td3lab("report", str(tmp_path / "missing"))
    assert empty.returncode == 2 and "does not exist" in empty.stderr and "Traceback" not in empty.stderr


def test_a_report_without_figures_writes_the_same_tables_and_no_figure(tmp_path):
    """write_report(figures=False) (the tests that read numbers, a notebook that wants the tables) writes the four
    tables byte for byte as the whole report does, and no PNG or PDF; the whole report draws its five figures."""
    from td3lab.analysis.report import write_report

    root = tmp_path / "s"
    for seed in (0, 1):
        fake_run(root, "baseline", seed, evals=[(600, -50.0 + seed), (1200, 10.0 + seed)], episodes=6)
    write_report(root, tmp_path / "whole", n_boot=50)
    write_report(root, tmp_path / "tables", n_boot=50, figures=False)
    tables = ["curves.csv", "summary.csv", "summary.md", "summary_runs.csv"]
    assert sorted(p.name for p in (tmp_path / "tables").iterdir()) == tables
    for name in tables:
        assert (tmp_path / "tables" / name).read_bytes() == (tmp_path / "whole" / name).read_bytes(), name
    assert len(list((tmp_path / "whole").glob("*.png"))) == 5 and len(list((tmp_path / "whole").glob("*.pdf"))) == 5
