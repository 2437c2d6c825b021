"""`td3lab bench --quick` runs and writes every field (speed is reported, never asserted)."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

from conftest import TRAIN


def test_bench_quick_writes_json(tmp_path):
    out = tmp_path / "bench.json"
    result = subprocess.run([str(Path(TRAIN).with_name("td3lab")), "bench", "--quick", "--repeats", "1",
                             "--json", str(out)], capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr
    data = json.loads(out.read_text())
    for key in ("update_per_s", "td3lab_steps_per_s", "two_run_steps_per_s", "two_run_scaling"):
        assert isinstance(data[key], float) and data[key] > 0, key
    assert data["two_run_scaling"] == data["samples"]["pair_aggregate"][0] / data["samples"]["single"][0]
    assert {"cpu", "cores", "python", "torch"} <= set(data["machine"])
    assert "two-run scaling" in result.stdout
