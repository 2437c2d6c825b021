"""Ship conf/ and sweeps/ inside the package, so a wheel (pip install ., pip install git+...) finds its configs.

The top-level folders stay the source; an editable install reads them in place.
"""

import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

ROOT = Path(__file__).resolve().parent


# Why a build step and not pyproject's package-dir/package-data: setuptools maps a folder into the package only as
# a package, so every config group folder (conf/ablation, conf/env, conf/protocol, conf/hydra/launcher, ...) would
# have to be listed by name, and a new group left off the list would be missing from the wheel without an error;
# copying the two trees whole cannot drift (tests/test_packaging.py installs the wheel and trains from it).
class BuildPyWithConfigs(build_py):
    def run(self) -> None:
        super().run()
        if getattr(self, "editable_mode", False):
            return
        for name in ("conf", "sweeps"):
            target = Path(self.build_lib) / "td3lab" / name
            shutil.rmtree(target, ignore_errors=True)
            shutil.copytree(ROOT / name, target, ignore=shutil.ignore_patterns("__pycache__"))


setup(cmdclass={"build_py": BuildPyWithConfigs})
