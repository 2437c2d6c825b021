"""The shipped study: `td3lab ship` copies completed runs only, and every committed report is what the committed
CSVs give now (regenerated here and compared number by number)."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import pandas as pd
import pytest
import torch
from helpers import REPO, TINY, attribution_switches, compose_cfg, fake_run

from td3lab import train
from td3lab.analysis.report import write_report
from td3lab.enjoy import load_actor
from td3lab.ship import SHIPPED, ship

COMMITTED = sorted((REPO / "results").glob("*/report/summary.csv"))
RESULTS_PAGE = REPO / "docs" / "results.md"  # where make report ... writes each study's block


def test_ship_copies_completed_runs_only_with_the_final_actor(tmp_path):
    study = tmp_path / "runs" / "s"
    train.run(compose_cfg(["env=pendulum", *TINY, "train.total_steps=400"]), study / "baseline" / "seed_0")
    train.run(compose_cfg(["env=pendulum", *TINY, "train.total_steps=400", "ablation=small_tau"]),
              study / "small_tau" / "seed_0")
    unfinished = study / "baseline" / "seed_1"
    shutil.copytree(study / "baseline" / "seed_0", unfinished)
    status = json.loads((unfinished / "status.json").read_text())
    (unfinished / "status.json").write_text(json.dumps({**status, "state": "running", "global_step": 200}))

    dest = tmp_path / "results" / "s"
    lines = ship(study, dest, {"baseline"}).lines
    assert any("baseline/seed_1: running at step 200, not shipped" in ln for ln in lines)
    assert not (dest / "baseline" / "seed_1").exists()
    shipped = dest / "baseline" / "seed_0"
    assert sorted(p.name for p in shipped.iterdir()) == sorted([*SHIPPED, "checkpoints"])
    assert [p.name for p in (shipped / "checkpoints").iterdir()] == ["actor_final.pt"]
    assert (shipped / "checkpoints" / "actor_final.pt").stat().st_size < 200_000  # the actor alone
    assert not (dest / "small_tau" / "seed_0" / "checkpoints").exists()  # no actor for other configurations
    for name in SHIPPED:
        assert (shipped / name).read_bytes() == (study / "baseline" / "seed_0" / name).read_bytes()
    actor, _ = load_actor(shipped, "actor_final")
    original = torch.load(study / "baseline" / "seed_0" / "checkpoints" / "latest.pt", weights_only=False)
    for k, v in original["agent"]["actor"].items():
        assert torch.equal(actor.state_dict()[k], v)
    assert all("already shipped" in ln or "not shipped" in ln for ln in ship(study, dest, {"baseline"}).lines)


@pytest.mark.parametrize("summary_csv", COMMITTED, ids=[p.parts[-3] for p in COMMITTED])
def test_committed_report_equals_what_the_committed_csvs_give(summary_csv, tmp_path):
    study = summary_csv.parent.parent
    write_report(study, tmp_path / "report", figures=False)  # its numbers and words; the figures are drawn by make
    committed = pd.read_csv(summary_csv)
    pd.testing.assert_frame_equal(pd.read_csv(tmp_path / "report" / "summary.csv"), committed, check_exact=False,
                                  rtol=1e-9)
    assert (summary_csv.parent / "summary.md").read_text() == (tmp_path / "report" / "summary.md").read_text()


@pytest.mark.parametrize("summary_csv", COMMITTED, ids=[p.parts[-3] for p in COMMITTED])
def test_the_results_page_shows_the_committed_table(summary_csv):
    from td3lab.analysis.blocks import link_from, readme_block

    study = summary_csv.parent.parent.name
    summary = summary_csv.parent / "summary.md"
    block = readme_block(study, summary.read_text(), runs_link=link_from(RESULTS_PAGE, summary))
    assert block in RESULTS_PAGE.read_text()


def test_update_readme_replaces_only_the_block(tmp_path):
    from td3lab.analysis.blocks import update_readme
    from td3lab.analysis.load import AnalysisError

    readme = tmp_path / "README.md"
    readme.write_text("intro\n<!-- results:s:start (td3lab report --readme) -->\nold\n<!-- results:s:end -->\nafter\n")
    assert update_readme(readme, "s", "# s\n\n| a |\n\n### Columns\n\n- a: b\n")
    assert readme.read_text() == ("intro\n<!-- results:s:start (td3lab report --readme) -->\n| a |\n"
                                  "<!-- results:s:end -->\nafter\n")
    assert not update_readme(readme, "s", "# s\n\n| a |\n\n### Columns\n")
    with pytest.raises(AnalysisError, match="markers"):
        update_readme(readme, "other", "x")
    with pytest.raises(AnalysisError, match=r"nowhere\.md: no such file; allowed: an existing markdown page"):
        update_readme(tmp_path / "docs" / "nowhere.md", "s", "x")
    with pytest.raises(AnalysisError, match=r": a directory, not a file; allowed: an existing markdown page"):
        update_readme(tmp_path, "s", "x")


def test_report_with_a_page_it_cannot_update_writes_nothing(tmp_path, capsys):
    """The page is checked before the report is written: exit 2 naming the page, no report folder, the page kept."""
    from td3lab.tools import main

    page = tmp_path / "page.md"
    page.write_text("no markers here\n")
    for readme, err in ((page, "has no '<!-- results:ablation_seed_budget:start ...'"),
                        (tmp_path / "nowhere.md", "nowhere.md: no such file; allowed")):
        with pytest.raises(SystemExit) as e:
            main(["report", str(REPO / "results" / "ablation_seed_budget"), "--out", str(tmp_path / "out"),
                  "--readme", str(readme)])
        assert e.value.code == 2 and err in capsys.readouterr().err and not (tmp_path / "out").exists()
    assert page.read_text() == "no markers here\n"


def test_ship_never_replaces_a_shipped_run_with_an_extended_one(tmp_path):
    """Stage 2 extends Stage 1's runs in place (300k -> 1M): shipping the study again must not overwrite the
    shipped shorter runs (the shipped report compares at their budget), yet still ships the study's other runs;
    the extended run ships elsewhere, and Stage 1's order of configurations stays."""
    study = tmp_path / "runs" / "s"
    base = ["env=pendulum", *TINY, "train.keep_buffer=true"]
    train.run(compose_cfg([*base, "train.total_steps=400"]), study / "baseline" / "seed_0")
    (study / "multirun.yaml").write_text("hydra:\n  sweeper:\n    params:\n      ablation: baseline,small_tau\n")
    dest = tmp_path / "results" / "s"
    ship(study, dest, {"baseline"})
    shipped = {p: p.read_bytes() for p in sorted(dest.rglob("*")) if p.is_file()}

    train.run(compose_cfg([*base, "train.total_steps=600"]), study / "baseline" / "seed_0")  # extended in place
    assert json.loads((study / "baseline" / "seed_0" / "status.json").read_text())["total_steps"] == 600
    train.run(compose_cfg([*base, "train.total_steps=400", "ablation=small_tau"]), study / "small_tau" / "seed_0")
    (study / "multirun.yaml").write_text("hydra:\n  sweeper:\n    params:\n      ablation: baseline\n")  # Stage 2's
    result = ship(study, dest, {"baseline"})
    assert len(result.conflicts) == 1
    assert "baseline/seed_0 holds a 400-step run; " in result.conflicts[0]
    assert result.conflicts[0].endswith("is a 600-step run: left as shipped")
    assert [ln.split(":")[0] for ln in result.lines] == ["small_tau/seed_0"]  # the rest of the study still ships
    assert {p: p.read_bytes() for p in shipped} == shipped  # the shipped baseline and the study's order, untouched
    assert (dest / "small_tau" / "seed_0" / "evals.csv").is_file()

    elsewhere = tmp_path / "results" / "s_600"
    result = ship(study, elsewhere, {"baseline"}, only={"baseline"})
    last_eval = json.loads((study / "baseline" / "seed_0" / "status.json").read_text())["last_eval"]
    assert result.conflicts == []
    assert result.lines == [f"baseline/seed_0: shipped (completed at step 600, last eval {last_eval:.1f})"]
    assert not (elsewhere / "small_tau").exists()
    assert json.loads((elsewhere / "baseline" / "seed_0" / "status.json").read_text())["global_step"] == 600
    # The same budget ships again over an older copy (a run that changed, e.g. its provenance).
    (elsewhere / "baseline" / "seed_0" / "status.json").write_text(
        json.dumps({"state": "completed", "total_steps": 600, "global_step": 600}))
    assert ship(study, elsewhere, {"baseline"}, only={"baseline"}).lines[0].startswith("baseline/seed_0: shipped")


def _fake_status(root, steps, name="baseline"):
    """A completed run of ``steps`` steps, written by hand (helpers.fake_run)."""
    return fake_run(root, name, 0, evals=[(steps, 1.0)], total=steps)


def test_ship_command_exits_1_naming_a_conflict_and_keeps_the_shipped_run(tmp_path, capsys):
    from td3lab.tools import main

    _fake_status(tmp_path / "runs" / "s", 400)
    kept = _fake_status(tmp_path / "results" / "s", 200) / "status.json"
    before = kept.read_bytes()
    with pytest.raises(SystemExit) as e:
        main(["ship", str(tmp_path / "runs" / "s"), "--to", str(tmp_path / "results" / "s")])
    assert e.value.code == 1
    err = capsys.readouterr().err
    assert "td3lab ship: not shipped:" in err and "holds a 200-step run" in err and "is a 400-step run" in err
    assert kept.read_bytes() == before
    with pytest.raises(SystemExit) as e:  # a name no run has: an error, not a silent success
        main(["ship", str(tmp_path / "runs" / "s"), "--to", str(tmp_path / "elsewhere"), "--only", "basline"])
    assert e.value.code == 1 and "no run named basline" in capsys.readouterr().err
    assert not (tmp_path / "elsewhere").exists()


# The loop comparisons `make report-stage3` and `make report-attribution` write: their labels and studies, as the
# Makefile gives them (the attribution: each switch shipped so far, in the Makefile's order).
LOOPS = {"loops": {"per_step": "results/ablation", "seed_study": "results/ablation_seed_study"},
         "attribution": {"per_step": "results/ablation",
                         **{s: f"results/attribution_{s}" for s in attribution_switches()
                            if (REPO / "results" / f"attribution_{s}").is_dir()},
                         "seed_study": "results/ablation_seed_study"}}
SHIPPED_LOOPS = [name for name in LOOPS if (REPO / "results" / name / "loops.md").is_file()]


@pytest.mark.parametrize("name", SHIPPED_LOOPS)
def test_committed_loop_comparison_is_what_the_committed_csvs_give(name, tmp_path, monkeypatch):
    from td3lab.analysis.blocks import readme_block
    from td3lab.analysis.loops import write_loops

    monkeypatch.chdir(REPO)  # the captions name the studies by their paths in the repository
    _, md = write_loops({label: Path(p) for label, p in LOOPS[name].items()}, tmp_path / name, figures=False)
    assert (REPO / "results" / name / "loops.md").read_text() == md
    if name == "loops":  # the claims of Stage 1 and Stage 3 side by side: on the page, a link, as each is above
        assert "(../results/loops/loops.md)" in RESULTS_PAGE.read_text()
        assert "<!-- results:loops:start" not in RESULTS_PAGE.read_text()
    else:
        assert readme_block(name, md, "td3lab compare --readme") in RESULTS_PAGE.read_text()
    headline = (tmp_path / name / "headline.md").read_text()
    assert (REPO / "results" / name / "headline.md").read_text() == headline


def _make_list(name: str) -> list:
    """A Makefile variable's comma-separated paths (make report-horizon's studies a loop)."""
    line = next(ln for ln in (REPO / "Makefile").read_text().splitlines() if ln.startswith(f"{name} "))
    return [Path(p) for p in line.split("=", 1)[1].strip().split(",")]


def test_the_readme_leads_with_the_committed_horizon_table(tmp_path, monkeypatch):
    """make report-horizon's table from the committed studies is results/horizon/horizon.md, and it is the README's
    first table, written by td3lab horizon --readme; no cell reads a 300k study without naming its budget."""
    from td3lab.analysis.blocks import readme_block
    from td3lab.analysis.horizon import load_studies, summarized, write_horizon

    monkeypatch.chdir(REPO)  # the captions name the studies by their paths in the repository
    loops = {"per_step": _make_list("HORIZON_PER_STEP"), "seed_study": _make_list("HORIZON_SEED_STUDY")}
    _, md = write_horizon(loops, tmp_path / "horizon", figures=False)
    assert (REPO / "results" / "horizon" / "horizon.md").read_text() == md
    readme = (REPO / "README.md").read_text()
    block = readme_block("horizon", md, "td3lab horizon --readme")
    assert block in readme
    first_table = next(i for i, ln in enumerate(readme.splitlines()) if ln.startswith("|"))
    assert readme.splitlines()[first_table] == md.split("\n\n")[2].splitlines()[0]
    # Every cell names the study it reads and that study's budget beside it: a 300k study's cell says 300k steps.
    budgets = {p.name: s.budget for ss in summarized(load_studies(loops)).values() for s in ss for p in [s.path]}
    for row in md.split("\n\n")[2].splitlines()[2:]:
        for cell in row.rstrip(" |").split(" | ")[3:]:
            named = re.findall(r"(?:· |\()(\w+)(?:, |; )", cell)
            assert named, cell
            for name in named:
                assert f"{name}, {budgets[name]}" in cell or f"{budgets[name]} ({name};" in cell, (name, cell)


def test_a_run_of_another_episode_budget_is_never_shipped_over_a_shipped_one(tmp_path):
    """The episode budget is a budget too: a run whose train.total_episodes differs from the shipped run's is left
    alone and named, as one of another step budget is."""
    study, dest = tmp_path / "runs", tmp_path / "results"
    fake_run(study, "baseline", 0, evals=[(600, -50.0)], total=600)
    ship(study, dest, set())
    status = study / "baseline" / "seed_0" / "status.json"
    status.write_text(status.read_text().replace('"total_steps": 600', '"total_steps": 600, "total_episodes": 3'))
    result = ship(study, dest, set())
    assert result.conflicts and "a 600-step run;" in result.conflicts[0] and "a 600-step, 3-episode run" in \
        result.conflicts[0]


def _status(run: Path, **change) -> None:
    """Edit a run's status.json: ``key=None`` removes the key (runs written before it existed)."""
    status = json.loads((run / "status.json").read_text())
    for key, value in change.items():
        status.pop(key, None) if value is None else status.update({key: value})
    (run / "status.json").write_text(json.dumps(status))


def test_ship_passes_over_what_it_cannot_ship_and_ships_the_rest(tmp_path):
    """In the study's sorted order: a run not started (no status.json yet: skipped without a line), a running one
    (not shipped, named), one already shipped (said so) and a new one (shipped): each is passed over, none ends the
    study. A ``.seed_0.shipping`` folder left by a ship that crashed midway is cleared, not an error."""
    study, dest = tmp_path / "runs", tmp_path / "results"
    for name in ("a_unstarted", "b_running", "c_shipped", "d_new"):
        fake_run(study, name, 0, evals=[(600, 10.0)], total=600)
    (study / "a_unstarted" / "seed_0" / "status.json").unlink()
    _status(study / "b_running" / "seed_0", state="running", global_step=300)
    ship(study, dest, set(), only={"c_shipped"})
    (dest / "d_new" / ".seed_0.shipping").mkdir(parents=True)
    (dest / "d_new" / ".seed_0.shipping" / "half.csv").write_text("torn")
    assert ship(study, dest, set()).lines == ["b_running/seed_0: running at step 300, not shipped",
                                              "c_shipped/seed_0: already shipped",
                                              "d_new/seed_0: shipped (completed at step 600, last eval 10.0)"]
    assert sorted(p.name for p in (dest / "d_new").iterdir()) == ["seed_0"]
    assert not (dest / "a_unstarted").exists() and not (dest / "b_running").exists()


def test_ship_keeps_the_final_actor_of_the_configurations_named_and_of_no_other(tmp_path):
    """A run of a configuration in ``actors`` ships checkpoints/actor_final.pt: {"actor": its latest.pt's actor
    weights}, copies of them (the critic, the optimisers and the buffer stay behind); the other configurations ship no
    checkpoints. The run's own latest.pt is left as it was."""
    study, dest = tmp_path / "runs", tmp_path / "results"
    weights = {}
    for i, name in enumerate(("a", "b", "c")):
        run = fake_run(study, name, 0, evals=[(600, 10.0)], total=600)
        weights[name] = {"0.weight": torch.full((3, 2), float(i)), "0.bias": torch.arange(3.0) + i}
        (run / "checkpoints").mkdir()
        torch.save({"agent": {"actor": weights[name], "critic": {"w": torch.zeros(200_000)}}, "buffer": [1, 2]},
                   run / "checkpoints" / "latest.pt")
    latest = (study / "a" / "seed_0" / "checkpoints" / "latest.pt").read_bytes()
    assert ship(study, dest, {"a", "c"}).lines == [f"{n}/seed_0: shipped (completed at step 600, last eval 10.0)"
                                                   for n in ("a", "b", "c")]
    for name in ("a", "c"):
        kept = dest / name / "seed_0" / "checkpoints"
        assert [p.name for p in kept.iterdir()] == ["actor_final.pt"]
        saved = torch.load(kept / "actor_final.pt", weights_only=True)
        assert list(saved) == ["actor"] and list(saved["actor"]) == ["0.weight", "0.bias"]
        assert all(torch.equal(saved["actor"][k], v) for k, v in weights[name].items())
        assert (kept / "actor_final.pt").stat().st_size < 10_000  # the actor alone, not the critic's 800 kB
    assert not (dest / "b" / "seed_0" / "checkpoints").exists()
    assert (study / "a" / "seed_0" / "checkpoints" / "latest.pt").read_bytes() == latest


def test_ship_names_a_conflict_and_still_ships_the_runs_after_it_into_a_new_folder(tmp_path):
    """A run of another budget than its shipped copy is named and left; the runs after it in the study's order
    still ship. A destination whose parents do not exist yet is made, with the sweep's order in it."""
    study, dest = tmp_path / "runs", tmp_path / "results" / "stage" / "s"
    fake_run(study, "a", 0, evals=[(600, 10.0)], total=600)
    fake_run(study, "b", 0, evals=[(600, 20.0)], total=600)
    (study / "multirun.yaml").write_text("hydra:\n  sweeper:\n    params:\n      ablation: a,b\n")
    assert not (tmp_path / "results").exists()
    assert ship(study, dest, set()).lines[1] == "b/seed_0: shipped (completed at step 600, last eval 20.0)"
    assert (dest / "multirun.yaml").read_text() == (study / "multirun.yaml").read_text()
    shutil.rmtree(dest / "a")
    fake_run(dest, "a", 0, evals=[(400, 10.0)], total=400)  # a shipped 400-step run of a
    shutil.rmtree(dest / "b")
    result = ship(study, dest, set())
    assert len(result.conflicts) == 1 and "a 400-step run;" in result.conflicts[0]
    assert result.lines == ["b/seed_0: shipped (completed at step 600, last eval 20.0)"]
    assert json.loads((dest / "a" / "seed_0" / "status.json").read_text())["global_step"] == 400


def test_ship_writes_the_sweeps_order_unless_the_shipped_one_names_as_many(tmp_path):
    """results/<study>/multirun.yaml, the study's order of configurations: copied where the destination has none
    (into a destination that already holds runs), or names fewer of the sweep's ablations; kept where it names all
    of them, the same ones (its own text stays) or more (Stage 2's sweep of the baseline alone keeps Stage 1's)."""
    study, dest = tmp_path / "runs", tmp_path / "results"
    fake_run(study, "baseline", 0, evals=[(600, 10.0)], total=600)
    fake_run(dest, "small_tau", 0, evals=[(600, 10.0)], total=600)  # the destination is there already

    def sweep(where: Path, names: str, seeds: str = "0") -> str:
        text = f"hydra:\n  sweeper:\n    params:\n      ablation: {names}\n      seed: {seeds}\n"
        (where / "multirun.yaml").write_text(text)
        return text

    source = sweep(study, "baseline,small_tau")
    ship(study, dest, set())
    assert (dest / "multirun.yaml").read_text() == source  # none there: copied
    fewer = sweep(dest, "baseline")
    ship(study, dest, set())
    assert (dest / "multirun.yaml").read_text() == source != fewer  # it named fewer: replaced
    same = sweep(dest, "small_tau,baseline", seeds="0,1,2")
    ship(study, dest, set())
    assert (dest / "multirun.yaml").read_text() == same  # the same names: kept as shipped
    more = sweep(dest, "baseline,small_tau,no_tpsn")
    ship(study, dest, set())
    assert (dest / "multirun.yaml").read_text() == more


def test_a_runs_budget_is_its_status_and_its_config_where_the_status_predates_it(tmp_path):
    """_budget: a status.json's total_steps and total_episodes, and where it has none (runs from before the key),
    the config's train.total_steps and train.total_episodes. Both statuses at 400 steps ship over each other even
    where the configs differ; a shipped status without the key reads its config's 400 against a new 600; episodes
    alike; with neither, the run is "an unknown-step run"."""
    study, dest = tmp_path / "runs", tmp_path / "results"
    src = fake_run(study, "baseline", 0, evals=[(400, 10.0)], total=400)
    ship(study, dest, set())
    shipped = dest / "baseline" / "seed_0"
    (src / "config.yaml").write_text((src / "config.yaml").read_text().replace("total_steps: 400", "total_steps: 600"))
    _status(src, last_eval=11.0)  # changed, the same status budget
    assert ship(study, dest, set()).lines == ["baseline/seed_0: shipped (completed at step 400, last eval 11.0)"]
    _status(shipped, total_steps=None)
    (shipped / "config.yaml").write_text((src / "config.yaml").read_text().replace("total_steps: 600",
                                                                                   "total_steps: 400"))
    _status(src, total_steps=600, last_eval=12.0)
    (conflict,) = ship(study, dest, set()).conflicts
    assert conflict == f"{shipped} holds a 400-step run; {src} is a 600-step run: left as shipped"
    _status(shipped, total_steps=600, total_episodes=3)
    (src / "config.yaml").write_text((src / "config.yaml").read_text() + "  total_episodes: 3\n")
    assert ship(study, dest, set()).lines[0].startswith("baseline/seed_0: shipped")  # 3 episodes from its config
    _status(shipped, total_steps=None, total_episodes=None, last_eval=1.0)
    (shipped / "config.yaml").write_text("name: baseline\nseed: 0\n")
    _status(src, last_eval=13.0)
    (conflict,) = ship(study, dest, set()).conflicts
    assert conflict == f"{shipped} holds an unknown-step run; {src} is a 600-step, 3-episode run: left as shipped"
    (shipped / "config.yaml").write_text("- not a mapping\n")  # a config that cannot be read: the status alone
    _status(src, last_eval=14.0)
    assert ship(study, dest, set()).conflicts == [conflict]

def test_enjoy_plays_a_shipped_runs_final_actor_when_it_has_no_latest(tmp_path):
    """As the README suggests: td3lab enjoy results/ablation/baseline/seed_0 (no latest.pt there) takes the final
    actor, and says so."""
    import subprocess

    from helpers import TRAIN

    run = REPO / "results" / "ablation" / "baseline" / "seed_0"
    assert not (run / "checkpoints" / "latest.pt").exists()
    out = tmp_path / "w.gif"
    result = subprocess.run([str(Path(TRAIN).with_name("td3lab")), "enjoy", str(run), "--episodes", "1",
                             "--max-steps", "5", "--out", str(out)], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    assert "playing actor_final.pt" in result.stdout and "episode 0: return" in result.stdout and out.is_file()


def test_committed_paper_comparison_is_what_the_committed_csvs_give(tmp_path, monkeypatch):
    """make report-paper-tasks (td3lab paper results/td3_paper_tasks ...) regenerates results/td3_paper_tasks/report
    and docs/results.md's td3_paper_curves block: both equal what the committed runs and reference give now; before
    any run of the paper's tasks is shipped, the block says so."""
    from td3lab.analysis.blocks import readme_block
    from td3lab.analysis.paper import write_comparison

    shipped = REPO / "results" / "td3_paper_tasks"
    block = RESULTS_PAGE.read_text().split("<!-- results:td3_paper_curves:start", 1)[1].split(
        "<!-- results:td3_paper_curves:end -->", 1)[0]
    completed = [f for f in shipped.rglob("status.json") if json.loads(f.read_text())["state"] == "completed"]
    if not completed:  # ship makes the folder (multirun.yaml) as soon as any run started
        assert "No run of the paper's tasks has been shipped yet." in block
        return
    monkeypatch.chdir(REPO)  # make report-paper-tasks runs from the repository's root with these relative paths
    import td3lab.analysis.paper as paper
    from td3lab.analysis.figures import save_figures

    drawn = {}
    monkeypatch.setattr(paper, "save_figures", lambda figs, out: drawn.update(figs) or save_figures(figs, out))
    out, md = write_comparison(Path("results/td3_paper_tasks"), Path("results/td3_paper_reference/learning_curves.csv"),
                               tmp_path / "report")
    committed = shipped / "report"
    assert (committed / "paper.md").read_text() == md
    pd.testing.assert_frame_equal(pd.read_csv(committed / "paper.csv"), pd.read_csv(out / "paper.csv"),
                                  check_exact=False, rtol=1e-9)
    assert readme_block("td3_paper_curves", md, "td3lab paper --readme") in RESULTS_PAGE.read_text()
    # The figure's footer: the page's provenance line, short (the same runs' commits, CPU and torch).
    commits, cpu, torch = re.search(r"^- td3lab: Made by td3lab commits (.+?) on (.+?), torch (\S+), gymnasium ",
                                    md, re.M).groups()
    footer = " ".join(drawn["paper_curves"].get_supxlabel().split())
    assert footer == f"runs made by td3lab {commits} on {cpu}, torch {torch}"


def test_the_results_page_writes_each_claims_files_rules_once():
    """docs/results.md's rules block holds every shipped claims file's verdict rules (claims.rules), and each is
    there once: the blocks that judge claims point to it instead of repeating it."""
    from td3lab.analysis.blocks import READING, rules_block
    from td3lab.analysis.claims import find_claims, rules
    from td3lab.analysis.horizon import WORDS, reading_lines

    page = RESULTS_PAGE.read_text()
    lines = reading_lines() + [rules(c) for c in find_claims((), every=True)]
    assert [c.path.name for c in find_claims((), every=True)] == ["seed_study.yaml", "td3_paper.yaml"]
    assert rules_block(lines) in page
    for line in lines:
        assert page.count(line) == 1, line
    assert all(f"*{word}*: " in lines[0] for word in WORDS)  # every verdict word defined, once
    assert "under-covers" in lines[1] and page.count("under-covers") == 1  # the small-n note, once
    assert page.count(f"under {READING}") >= 6  # each stage's block points to it
    assert "## How to read a verdict\n" in page and "#how-to-read-a-verdict" in READING


def test_a_pages_block_prints_each_table_once_and_links_the_runs():
    """A report's summary.md repeats its table's rows under each claims section, and lists every run; on the
    results page the table is printed once and the runs' table is a link to the report."""
    from td3lab.analysis.blocks import readme_block

    head = "| configuration | n | mean |\n|---|---|---|"
    summary = "\n\n".join([
        "# s", f"{head}\n| baseline | 3 | 1.0 |\n| small_tau | 3 | 2.0 |", "- Runs counted: 6",
        "| configuration | seed | state | final score |\n|---|---|---|---|\n| baseline | 0 | completed | 1.0 |",
        "#### The study's claims", f"{head}\n| small_tau | 3 | 2.0 |", "- **small_tau**: refuted",
        "### Columns", "- n: runs"])
    block = readme_block("s", summary, runs_link="../results/s/report/summary.md")
    assert block.count(head) == 1
    assert "| baseline | 0 | completed |" not in block
    assert "Each run's row and line (its final score, first eval >= 0, dips, how its last episodes end, value bias, " \
           "commits): [../results/s/report/summary.md](../results/s/report/summary.md)." in block
    assert "##### The study's claims\n\n- **small_tau**: refuted" in block and "Columns" not in block
    kept = readme_block("s", summary)  # no link: the runs' table stays
    assert "| baseline | 0 | completed |" in kept and kept.count(head) == 1


def test_a_pages_block_leaves_each_seeds_line_and_the_small_n_notes_to_the_report():
    """On the results page a claim's line ends at its counts: each seed's line stays in the linked summary.md, and
    what the table's columns show (dips) is not said again; the caption's two small-n notes become one pointer to
    How to read a verdict, which keeps the block's n."""
    from td3lab.analysis.blocks import READING, readme_block

    claim = ("- **small_tau** (the study: never rises above 0): **refuted** (2 of 3 evaluated >= 0; n=3); 0 of 3 "
             "evaluated >= 300; P(> baseline) 0.44; dips 3.0 a run (baseline 0.3); 1 of 3 seeds walk to the end in "
             "their last 20% of episodes. seed 0: first eval >= 0 "
             "at 180k, final 85.5, 8 dips, walks 7%, falls 93%, stands 0%, times out 0%; seed 1: first eval >= 0 "
             "never, final -107.5, 0 dips, walks 0%, falls 0%, stands 100%, times out 0%.")
    caption = "\n".join(["- Runs counted: 6",
                         "- Intervals: 95% percentile bootstrap over runs (2000 resamples, seed 0).",
                         "- With fewer than 5 runs (here n = 1-3) a percentile interval on n runs is close to [min, "
                         "max] of the runs and under-covers; judge on counts too.",
                         "- Below 4 runs a cell the IQM (a 25% trimmed mean) trims no run and is the mean: those "
                         "cells give the mean.", "- Made by td3lab commits abc1234"])
    summary = "\n\n".join(["# s", "| configuration | n |\n|---|---|\n| small_tau | 3 |", caption,
                           "#### The study's claims", claim])
    block = readme_block("s", summary, runs_link="../results/s/report/summary.md")
    assert "- **small_tau** (the study: never rises above 0): **refuted** (2 of 3 evaluated >= 0; n=3); 1 of 3 " \
           "seeds walk to the end in their last 20% of episodes.\n" in block + "\n"  # dips: the table's column
    assert "seed 0:" not in block and "seed 1:" not in block and "first eval >= 0 at 180k" not in block
    assert (f"- Intervals: 95% percentile bootstrap over runs (2000 resamples, seed 0); at n = 1-3 about [min, max] "
            f"of the runs, and the IQM is the mean below 4 runs: {READING}.\n- Made by td3lab commits abc1234") in block
    assert "under-covers" not in block and "Below 4 runs a cell" not in block
    assert "seed 0: first eval >= 0 at 180k" in readme_block("s", summary)  # no report to link: the lines stay
    ten = readme_block("s", summary.replace("2 of 3 evaluated >= 0; n=3", "9 of 12 evaluated >= 0; n=12"),
                       runs_link="../results/s/report/summary.md")
    assert "(9 of 12 evaluated >= 0; n=12); 1 of 3 seeds walk" in ten  # n of two digits: the echo goes too
