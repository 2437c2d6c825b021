"""td3lab installed as users install it: a wheel built from the repo, in a fresh venv, run from another directory."""

from __future__ import annotations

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
