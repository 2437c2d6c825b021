"""td3lab.analysis end to end on studies trained here: td3lab report's files, the figures' colours, a key sweep in
one command, the notebook, summarize, `td3lab enjoy` on a run; and the package's imports (no torch, nothing of
training, matplotlib's state untouched). On studies written by hand: test_load, test_stats, test_curves,
test_figures and test_report."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from helpers import REPO, TRAIN, run_cli, td3lab

from td3lab.analysis import load_runs, summarize
from td3lab.analysis.figures import figures
from td3lab.analysis.report import build

TD3LAB = str(Path(TRAIN).with_name("td3lab"))


def test_analysis_does_not_import_torch_or_training_nor_touch_matplotlib_state():
    code = ("import matplotlib; before = (matplotlib.get_backend(), dict(matplotlib.rcParams)); "
            "import sys, td3lab.analysis, td3lab.analysis.report; "
            "bad = [m for m in ('torch', 'td3lab.train', 'td3lab.td3', 'gymnasium') if m in sys.modules]; "
            "after = (matplotlib.get_backend(), dict(matplotlib.rcParams)); "
            "print(bad, before == after); sys.exit(1 if bad or before != after else 0)")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr


ABLATIONS = ["baseline", "no_target_noise", "policy_delay_3"]


@pytest.fixture(scope="module")
def study(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("study")
    result = run_cli(["+sweep=quick", f"ablation={','.join(ABLATIONS)}", "seed=0,1", "hydra.launcher.n_jobs=2",
                      "agent.hidden_sizes=[32,32]", "agent.start_steps=200", "agent.batch_size=32",
                      "train.total_steps=1200", "train.eval_every=300", "train.eval_episodes=2",
                      "train.log_losses_every=100"], cwd=root)
    assert result.returncode == 0, result.stderr
    return root / "runs" / "quick"


def _one(study: Path, name: str, seed: int) -> Path:
    (d,) = study.glob(f"{name}/*/seed_{seed}")
    return d


def test_report_writes_every_file_with_the_right_rows(study, tmp_path):
    out = tmp_path / "report"
    result = td3lab("report", str(study), "--out", str(out))
    assert result.returncode == 0, result.stderr
    for name in ("training_returns", "eval_returns", "final_scores", "value_bias", "performance_profile"):
        for ext in ("png", "pdf"):
            assert (out / f"{name}.{ext}").stat().st_size > 1000
    summary = pd.read_csv(out / "summary.csv")
    assert summary["configuration"].tolist() == ABLATIONS  # the sweep's own order, baseline first
    assert summary["n"].tolist() == [2, 2, 2]
    assert (summary["iqm_lo"] <= summary["iqm"]).all() and (summary["iqm"] <= summary["iqm_hi"]).all()
    # The final score by hand: the evaluations at >= 960 of 1200 (1200 alone), the IQM of two seeds their mean.
    scores = [pd.read_csv(_one(study, "baseline", s) / "evals.csv").set_index("global_step").loc[1200, "eval_mean"]
              for s in (0, 1)]
    assert summary.loc[0, "iqm"] == pytest.approx(np.mean(scores))
    runs = pd.read_csv(out / "summary_runs.csv")
    assert len(runs) == 6 and runs["final_evals"].eq(1).all() and runs["included"].all()
    curves = pd.read_csv(out / "curves.csv")
    assert set(curves["curve"]) >= {"eval_mean", "value_bias", "train_return_episode", "performance_profile"}
    ev = curves[(curves["curve"] == "eval_mean") & (curves["configuration"] == "baseline")]
    assert ev["x"].tolist() == [300, 600, 900, 1200] and ev["n"].eq(2).all()
    md = (out / "summary.md").read_text()
    assert "| baseline | 2 |" in md and "### Columns" in md and "Bonferroni" in md
    assert "| baseline | 2 |" in result.stdout


def test_each_figure_uses_one_colour_a_configuration(study):
    from matplotlib.colors import to_hex


    figs = figures(*build(study, n_boot=200))
    colours = {}
    for name, fig in figs.items():
        if name == "final_scores":  # no legend: each row's tick label names the configuration and its n
            ticks = [t.get_text() for t in fig.axes[0].get_yticklabels()]
            assert ticks == [f"{a} (n=2)" for a in ABLATIONS][::-1] or ticks == [f"{a} (n=2)" for a in ABLATIONS]
            continue
        # Legends sit outside the data: beside the axes, or the figure's own for two panels.
        legend = next((ax.get_legend() for ax in fig.axes if ax.get_legend() is not None), None) or fig.legends[0]
        # The small multiples add the baseline's mean drawn in every panel ("baseline: mean, in every panel").
        names = [t.get_text().split(",")[0].split(" (")[0].split(":")[0] for t in legend.get_texts()]
        assert list(dict.fromkeys(names)) == ABLATIONS, name
        assert all("n=2" in t.get_text() for t in legend.get_texts()), name
        assert any(ax.get_xlabel() for ax in fig.axes) and fig.axes[0].get_ylabel(), name
        by_name = {}
        for n, h in zip(names, legend.legend_handles, strict=True):
            assert by_name.setdefault(n, to_hex(h.get_color())) == to_hex(h.get_color()), (name, n)
        colours[name] = [by_name[n] for n in ABLATIONS]
    assert len({tuple(c) for c in colours.values()}) == 1, colours  # the same colour per configuration everywhere
    assert colours["eval_returns"][0] == "#111111"  # the baseline black


def test_a_sweep_over_a_key_is_one_command_and_separate_configurations(tmp_cwd):
    result = run_cli(["+sweep=quick", "ablation=baseline", "seed=0", "agent.tau=0.005,0.001",
                      "hydra.launcher.n_jobs=2", "agent.hidden_sizes=[16]", "agent.start_steps=100",
                      "train.total_steps=400", "train.eval_every=200", "train.eval_episodes=1"], cwd=tmp_cwd)
    assert result.returncode == 0, result.stderr
    dirs = sorted((tmp_cwd / "runs" / "quick" / "baseline").glob("*/seed_0"))
    assert len(dirs) == 2 and "agent.tau=0.001" in str(dirs[0]) and "agent.tau=0.005" in str(dirs[1])
    report = td3lab("report", str(tmp_cwd / "runs" / "quick"), "--out", str(tmp_cwd / "r"))
    assert report.returncode == 0, report.stderr
    assert pd.read_csv(tmp_cwd / "r" / "summary.csv")["configuration"].tolist() == [
        "baseline · agent.tau=0.001", "baseline · agent.tau=0.005"]
    assert (tmp_cwd / "r" / "dose_response_baseline_agent.tau.png").exists()


def test_notebook_executes(study):
    import nbformat
    from nbclient import NotebookClient

    nb = nbformat.read(REPO / "analysis" / "ablation_study.ipynb", as_version=4)
    os.environ["TD3LAB_STUDY"] = str(study)
    try:
        NotebookClient(nb, timeout=300, kernel_name="python3",
                       resources={"metadata": {"path": str(REPO / "analysis")}}).execute()
    finally:
        del os.environ["TD3LAB_STUDY"]
    text = "".join(o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []))
    assert "6 runs of 3 configurations" in text and "P(no_target_noise > baseline)" in text


def test_enjoy_writes_a_gif_with_one_frame_a_step(study, tmp_path):
    from PIL import Image

    gif = tmp_path / "walker.gif"
    run = _one(study, "baseline", 0)
    result = subprocess.run([TD3LAB, "enjoy", str(run), "--episodes", "2", "--max-steps", "7", "--out", str(gif)],
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert result.stdout.count("length 7") == 2
    assert Image.open(gif).n_frames == 2 * (7 + 1)  # each episode's first frame, then one a step
    missing = subprocess.run([TD3LAB, "enjoy", str(run), "--checkpoint", "actor_ep9"], capture_output=True, text=True)
    assert missing.returncode == 2 and "no checkpoint actor_ep9.pt" in missing.stderr and "latest" in missing.stderr


def test_summarize_api_for_notebooks(study):
    summary, table = summarize(load_runs(study), n_boot=200)
    assert summary["configuration"].tolist() == ABLATIONS and len(table) == 6
