"""The report's tables and captions (td3lab.analysis.tables, td3lab.analysis.captions) on studies written by hand:
small n said plainly (no IQM column that repeats the mean), the CPU kinds a study's runs come from, and where they
are named."""

from __future__ import annotations

import json

import pytest
from helpers import fake_run

from td3lab.analysis import load_runs
from td3lab.analysis.captions import caption, cpu_kinds
from td3lab.analysis.stats import summarize
from td3lab.analysis.tables import markdown_table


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
    import subprocess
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
