"""td3lab saturation: a saved actor's actions at the bounds and its layers, on actors whose every layer is set by
hand, and the shipped measurement of Stage 4's stuck seed as the command gives it."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest
import torch
from helpers import REPO, TRAIN

from td3lab.networks import Actor
from td3lab.saturation import markdown, measure

TD3LAB = str(Path(TRAIN).with_name("td3lab"))
STUCK = REPO / "results" / "stage4_stuck_seed"


def _run_dir(tmp_path: Path, first_bias: float, second_bias: float, out_bias: list[float]) -> Path:
    """A BipedalWalker-v3 run dir whose actor (24-8-6-4) has zero weights: layer 1 outputs ``first_bias`` on every
    state, layer 2 ``second_bias`` (its input is ReLU'd), the output layer ``out_bias``: u = out_bias always."""
    d = tmp_path / "run"
    (d / "checkpoints").mkdir(parents=True)
    (d / "config.yaml").write_text("name: x\nseed: 0\nenv:\n  id: BipedalWalker-v3\nagent:\n  hidden_sizes: [8, 6]\n"
                                   "  gamma: 0.99\ntrain:\n  eval_episodes: 1\n")
    actor = Actor(24, 4, [8, 6], torch.zeros(4), torch.ones(4))
    with torch.no_grad():
        for p in actor.parameters():
            p.zero_()
        actor.net[0].bias.fill_(first_bias)
        actor.net[2].bias.fill_(second_bias)
        actor.net[4].bias.copy_(torch.tensor(out_bias))
    torch.save({"actor": actor.state_dict()}, d / "checkpoints" / "hand.pt")
    return d


def test_an_actor_pinned_on_two_components_is_at_its_bounds_half_the_time(tmp_path):
    """u = (50, -50, 0, 0.5) on every state: tanh(50) and tanh(-50) are +-1 in float32, tanh(0.5) = 0.46: two of
    four components at a bound on every step, so 0.5 of all; layer 1 (bias -1) never fires: 8 of 8 dead; layer
    2 (bias 1) always fires: none dead, firing fraction 1."""
    r = measure(_run_dir(tmp_path, -1.0, 1.0, [50.0, -50.0, 0.0, 0.5]), "hand")
    assert r["eval_at_bounds"] == 0.5 and r["steps"] > 0
    assert [(h["dead"], h["units"], h["firing_fraction"]) for h in r["hidden"]] == [(8, 8, 0.0), (0, 6, 1.0)]
    out = r["output"]
    assert [o["tanh_at_bound"] for o in out] == [1.0, 1.0, 0.0, 0.0]
    assert [o["sign"] for o in out] == [1, -1, 0, 1]
    assert [o["u_abs_min"] for o in out] == [50.0, 50.0, 0.0, 0.5]


def test_an_actor_at_rest_is_never_at_a_bound(tmp_path):
    """u = 0: every action 0, none at a bound; layer 1 (bias 0) never fires (ReLU(0) = 0 counts as not firing)."""
    r = measure(_run_dir(tmp_path, 0.0, -1.0, [0.0, 0.0, 0.0, 0.0]), "hand")
    assert r["eval_at_bounds"] == 0.0
    assert [h["dead"] for h in r["hidden"]] == [8, 6]
    assert [o["tanh_at_bound"] for o in r["output"]] == [0.0] * 4


def test_td3lab_saturation_refuses_a_missing_checkpoint_and_writes_nothing(tmp_path):
    d = _run_dir(tmp_path, 1.0, 1.0, [0.0] * 4)
    r = subprocess.run([TD3LAB, "saturation", str(d), "--checkpoint", "hand", "--checkpoint", "nope",
                        "--out", str(tmp_path / "out")], capture_output=True, text=True, timeout=300)
    assert r.returncode == 2 and "no checkpoint nope.pt" in r.stderr and "there are: hand" in r.stderr, r.stderr
    assert not (tmp_path / "out").exists()


def _same(measured, committed) -> bool:
    """Equal, but for floats off by float32's rounding (a relative 1e-5): the same keys, lengths, ints and words."""
    if isinstance(committed, dict):
        return isinstance(measured, dict) and measured.keys() == committed.keys() and all(
            _same(measured[k], committed[k]) for k in committed)
    if isinstance(committed, list):
        return (isinstance(measured, list) and len(measured) == len(committed)
                and all(_same(a, b) for a, b in zip(measured, committed, strict=True)))
    if isinstance(committed, float) and not isinstance(measured, bool):
        return measured == pytest.approx(committed, rel=1e-5, abs=1e-9)
    return type(measured) is type(committed) and measured == committed


def test_the_comparison_with_the_committed_measurement_allows_float32_rounding_and_nothing_else():
    row = {"checkpoint": "actor_final", "episodes": 10, "output": [{"component": 0, "u_mean": -21.367260600566865}]}
    rounded = {"checkpoint": "actor_final", "episodes": 10, "output": [{"component": 0, "u_mean": -21.367260353803633}]}
    assert _same(rounded, row)
    assert not _same({**rounded, "episodes": 9}, row)
    assert not _same({**rounded, "output": [{"component": 0, "u_mean": -21.3675}]}, row)  # 1.1e-5 off
    assert not _same({**rounded, "output": []}, row) and not _same({**rounded, "checkpoint": "actor"}, row)


@pytest.mark.skipif(not (STUCK / "saturation.json").is_file(), reason="the stuck seed's measurement is not shipped")
def test_the_shipped_stuck_seeds_final_actor_measures_as_committed():
    """The committed saturation.json's final actor is what td3lab saturation measures on the shipped actor now:
    every action component at a bound on every step of its ten evaluation episodes. Counts and fractions are equal;
    the pre-activations to float32's rounding, which differs by CPU kind (measured on an AMD EPYC, rerun on Intel
    Xeons: the seventh significant digit moves)."""
    committed = json.loads((STUCK / "saturation.json").read_text())
    final = next(r for r in committed["checkpoints"] if r["checkpoint"] == "actor_final")
    assert _same(measure(REPO / committed["run_dir"], "actor_final"), final)
    assert final["eval_at_bounds"] == 1.0 and final["episodes"] == 10
    # docs/results.md shows the committed table, as td3lab saturation --readme wrote it from these rows.
    assert markdown(committed["checkpoints"]) == (STUCK / "saturation.md").read_text()
    lines = (STUCK / "saturation.md").read_text().splitlines()
    assert len({line.count("|") for line in lines}) == 1  # every row has the header's columns: no "|" in a cell
    assert "<!-- results:saturation:start (td3lab saturation --readme) -->\n" + markdown(committed["checkpoints"]) + \
        "<!-- results:saturation:end -->" in (REPO / "docs" / "results.md").read_text()
