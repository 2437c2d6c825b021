"""td3lab installed as users install it: a wheel built from the repo, in a fresh venv, run from another directory."""

from __future__ import annotations

import re
import subprocess
import sys
import sysconfig
from pathlib import Path

from helpers import REPO


def test_wheel_in_a_fresh_venv_trains_and_reports(tmp_path):
    wheels = tmp_path / "wheels"
    build = subprocess.run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "--no-build-isolation",
                            "-w", str(wheels), str(REPO)], capture_output=True, text=True, timeout=300)
    assert build.returncode == 0, build.stderr
    (wheel,) = wheels.glob("td3lab-*.whl")

    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True, timeout=120)
    py = venv / "bin" / "python"
    site = Path(subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                               capture_output=True, text=True, check=True).stdout.strip())
    # The dependencies (torch, gymnasium, hydra, ...) come from this test's environment, behind the fresh
    # venv's own site-packages: td3lab itself is found there first, from the wheel.
    deps = sysconfig.get_paths()["purelib"]
    (site / "_deps_from_test_env.pth").write_text(f"import site; site.addsitedir({deps!r})\n")
    install = subprocess.run([sys.executable, "-m", "pip", "--python", str(py), "install", "--quiet", "--no-deps",
                              str(wheel)], capture_output=True, text=True, timeout=300)
    assert install.returncode == 0, install.stderr

    elsewhere = tmp_path / "somewhere_else"
    elsewhere.mkdir()
    where = subprocess.run([str(py), "-c", "import td3lab; print(td3lab.__file__)"], cwd=elsewhere,
                           capture_output=True, text=True, check=True).stdout.strip()
    assert Path(where).is_relative_to(site), where  # the installed package, not the repo's src/
    assert (Path(where).parent / "conf" / "config.yaml").is_file()

    run_dir = elsewhere / "runs" / "p"
    train = subprocess.run([str(venv / "bin" / "td3lab-train"), "env=pendulum", "agent.hidden_sizes=[16,16]",
                            "agent.start_steps=100", "train.total_steps=400", "train.eval_every=200",
                            "train.eval_episodes=1", f"hydra.run.dir={run_dir}"],
                           cwd=elsewhere, capture_output=True, text=True, timeout=300)
    assert train.returncode == 0, train.stderr
    assert "completed at step 400" in train.stdout
    report = subprocess.run([str(venv / "bin" / "td3lab"), "report", str(run_dir.parent), "--out", "rep"],
                            cwd=elsewhere, capture_output=True, text=True, timeout=300)
    assert report.returncode == 0, report.stderr
    assert (elsewhere / "rep" / "summary.csv").is_file()


def test_the_analysis_install_regenerates_a_shipped_report_byte_identical_without_the_training_stack(tmp_path):
    """make setup-analysis (what every make report* target installs) holds the analysis's libraries at
    pyproject.toml's ranges and td3lab without its dependencies: no torch, gymnasium or hydra, and from it
    td3lab report writes Stage 2's shipped report, every file byte for byte."""
    venv = tmp_path / "venv"
    setup = subprocess.run(["make", "setup-analysis", f"VENV={venv}", f"PYTHON={sys.executable}"], cwd=REPO,
                           capture_output=True, text=True, timeout=900)
    assert setup.returncode == 0, setup.stdout + setup.stderr
    wanted = (venv / "analysis-requirements.txt").read_text().split()
    assert sorted(re.match(r"[\w.-]+", w).group(0).lower() for w in wanted) == \
        ["matplotlib", "numpy", "omegaconf", "pandas", "pyyaml", "scipy"]
    for heavy in ("torch", "gymnasium", "hydra"):
        probe = subprocess.run([str(venv / "bin" / "python"), "-c", f"import {heavy}"], capture_output=True)
        assert probe.returncode != 0, f"{heavy} is installed in the analysis venv"
    shipped = REPO / "results" / "ablation_1m" / "report"
    out = tmp_path / "report"
    report = subprocess.run([str(venv / "bin" / "td3lab"), "report", "results/ablation_1m", "--out", str(out)],
                            cwd=REPO, capture_output=True, text=True, timeout=600)
    assert report.returncode == 0, report.stdout + report.stderr
    names = sorted(p.name for p in shipped.iterdir())
    assert sorted(p.name for p in out.iterdir()) == names and "summary.md" in names and "eval_returns.png" in names
    for name in names:
        assert (out / name).read_bytes() == (shipped / name).read_bytes(), name


def test_every_report_target_installs_only_the_analysis():
    """The make report* targets that read CSVs depend on the analysis install, not the training stack's; the one
    that runs actors (report-stuck-seed, td3lab saturation) needs torch."""
    makefile = (REPO / "Makefile").read_text()
    targets = dict(re.findall(r"^(report[\w-]*): (\S+)$", makefile, re.M))
    assert set(targets) >= {"report", "report-stage2", "report-stage3", "report-attribution", "report-stage4",
                            "report-paper-tasks", "report-horizon", "report-stuck-seed"}
    assert {t for t, stamp in targets.items() if stamp != "$(ANALYSIS_STAMP)"} == {"report-stuck-seed"}
