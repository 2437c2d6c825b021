"""Every test module is in the quick tier or the whole suite only (tests/helpers.py): a new module is classified."""

from __future__ import annotations

from helpers import FULL_ONLY_MODULES, QUICK_MODULES, REPO


def test_every_test_module_is_in_one_tier():
    modules = {p.stem for p in (REPO / "tests").glob("test_*.py")}
    assert not QUICK_MODULES & FULL_ONLY_MODULES
    assert modules == QUICK_MODULES | FULL_ONLY_MODULES
