"""Every benchmark script still imports against the code it measures (a renamed module must not rot them)."""

from __future__ import annotations

import runpy
import sys
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"


@pytest.mark.parametrize("script", sorted(p.name for p in BENCHMARKS.glob("*.py")))
def test_the_benchmark_script_imports(script, monkeypatch):
    monkeypatch.syspath_prepend(str(BENCHMARKS))  # as `python benchmarks/<script>` runs it: its folder first
    namespace = runpy.run_path(str(BENCHMARKS / script), run_name="benchmark_import_check")
    assert callable(namespace.get("main")) or any(callable(v) and getattr(v, "__module__", None) ==
                                                  "benchmark_import_check" for v in namespace.values())
    assert "benchmark_import_check" not in sys.modules
