"""The report's figures (td3lab.analysis.figures, drawn by plots.py) on small studies written by hand: a key sweep's
dose response beside a longer baseline, titles and footers inside the page, the final-score panels, the small
multiples."""

from __future__ import annotations

import pytest
from helpers import fake_run, report_of

from td3lab.analysis import load_runs
from td3lab.analysis.figures import figures
from td3lab.analysis.plots import footer
from td3lab.analysis.report import build


def test_a_key_sweep_keeps_its_dose_response_beside_a_longer_baseline(tmp_path):
    """A tau sweep at 1,200 steps and a baseline run to 2,400: two keys differ among the baselines (tau and the
    budget), yet the sweep's figure is drawn, for its own budget, from its three configurations alone."""
    root = tmp_path / "s"
    for tau, score in ((0.005, 60.0), (0.002, 40.0), (0.001, 20.0)):
        fake_run(root, "baseline", 0, evals=[(1200, score)], tau=tau, sub=f"agent.tau={tau}")
    fake_run(root, "baseline", 1, evals=[(2400, 90.0)], total=2400, sub="long")
    from td3lab.analysis.figures import swept_keys

    assert swept_keys(load_runs(root)) == [("baseline", "agent.tau", 1200)]
    _, _, _, out = report_of(root, tmp_path, figures=True)
    assert (out / "dose_response_baseline_agent.tau_1200_steps.png").exists()
    assert not list(out.glob("dose_response_*2400*"))


def test_a_one_configuration_figure_keeps_its_whole_title_inside(tmp_path):
    """Stage 2's report has one panel: the title, the seed legend's line and the footer saying where the runs came
    from are wrapped, not cut off at the edge."""
    root = tmp_path / "s"
    fake_run(root, "baseline", 0, evals=[(600, -50.0), (1200, 10.0)], episodes=6)
    checked = 0
    for stem, fig in figures(*build(root, n_boot=50)).items():
        footer(fig, "runs made by td3lab 0123abc on a machine with a long name (2 cores), torch 2.13.0+cpu")
        renderer = fig.canvas.get_renderer()
        fig.draw(renderer)
        for text in (fig._suptitle, fig._supxlabel):
            if text is not None:
                box, page = text.get_window_extent(renderer), fig.bbox
                assert page.x0 <= box.x0 and box.x1 <= page.x1, (stem, text.get_text(), box, page)
                checked += 1
    assert checked >= 7  # the two seed figures' titles, and every figure's footer


def test_the_final_score_figure_compares_with_the_baseline_only_where_there_is_something_to_compare(tmp_path):
    """A study of the baseline alone (Stage 2) draws its final score only, not two empty comparison panels; with
    an ablation beside it, the IQM difference and P(> baseline) panels each hold the ablation's point."""
    root = tmp_path / "s"
    fake_run(root, "baseline", 0, evals=[(600, -50.0), (1200, 10.0)], episodes=6)
    fig = figures(*build(root, n_boot=50))["final_scores"]
    assert [ax.get_title().split("\n")[0] for ax in fig.axes] == ["Pendulum-v1 final score"]
    fake_run(root, "small_tau", 0, evals=[(600, -80.0), (1200, -60.0)], episodes=6)
    fig = figures(*build(root, n_boot=50))["final_scores"]
    assert [ax.get_title().split("\n")[0] for ax in fig.axes] == [
        "Pendulum-v1 final score", "mean - baseline", "P(configuration > baseline)"]  # one run a side: the mean
    # One point a configuration in the first panel; the ablation's alone in the other two: -60 - 10, and 0 of 1.
    assert [len(ax.containers) for ax in fig.axes] == [2, 1, 1]
    (d,), (p,) = (ax.containers[0].lines[0].get_xdata() for ax in fig.axes[1:])
    assert (d, p) == (-70.0, 0.0)


def test_the_studys_two_figures_are_small_multiples_with_every_seed_a_line(tmp_path):
    """One panel a configuration: each seed a thin line ending in its outcome's marker, the mean bold, the
    baseline's mean in the other panels, a band only at n >= 5, and the episode axis where each panel's runs end."""
    import matplotlib.pyplot as plt

    root = tmp_path / "s"
    for seed in (0, 1):
        fake_run(root, "baseline", seed, evals=[(600, -50.0 + seed), (1200, 10.0)], episodes=6)
    for seed in range(5):
        fake_run(root, "small_tau", seed, evals=[(600, -80.0 - seed), (1200, -60.0)], episodes=8 + seed)
    claims = tmp_path / "claims.yaml"
    claims.write_text("studies: [s]\nenv: Pendulum-v1\noutcomes: {walk_return: 0}\nclaims:\n"
                      "  - {configuration: small_tau, words: x, checks: [{measure: dips, at_least: 1}]}\n")
    figs = figures(*build(root, n_boot=50, claims=claims))
    for stem in ("eval_returns", "training_returns"):
        fig = figs[stem]
        base_ax, tau_ax = [ax for ax in fig.axes if ax.get_visible()]
        assert (base_ax.get_title(), tau_ax.get_title()) == ("baseline (n=2)", "small_tau (n=5)"), stem

        def widths(ax):
            return sorted(ln.get_linewidth() for ln in ax.get_lines() if ln.get_linestyle() != "None"
                          and ln.get_linestyle() != "--")

        assert widths(base_ax) == [0.6, 0.6, 1.8], stem  # two seeds and their mean
        assert widths(tau_ax) == [0.6] * 5 + [1.3, 1.8], stem  # five seeds, the baseline's mean, their mean
        assert len(base_ax.collections) == 0 and len(tau_ax.collections) == 1, stem  # a band only at n = 5
        # Every episode is cut by the time limit below 0: each seed's line ends in the 'stands' marker.
        assert [ln.get_marker() for ln in tau_ax.get_lines() if ln.get_linestyle() == "None"] == ["s"] * 5, stem
    train = figs["training_returns"]
    base_ax, tau_ax = [ax for ax in train.axes if ax.get_visible()]
    assert base_ax.get_xlim()[1] == pytest.approx(6 * 1.04) and tau_ax.get_xlim()[1] == pytest.approx(12 * 1.04)
    for fig in figs.values():
        plt.close(fig)
