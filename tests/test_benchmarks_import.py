"""Every benchmark script still imports against the code it measures (a renamed module must not rot them).

The scripts' top-level code runs in a fresh interpreter, so whatever it sets (environment variables, say)
stays out of the test process.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"

PROBE = """
import runpy, sys, traceback
sys.path.insert(0, sys.argv[1])  # as `python benchmarks/<script>` runs it: its folder first
failed = []
for script in sys.argv[2:]:
    try:
        namespace = runpy.run_path(script, run_name="benchmark_import_check")
    except BaseException:
        failed.append("FAILED " + script + ": " + traceback.format_exc(limit=1).strip().splitlines()[-1])
        continue
    if not any(callable(v) and getattr(v, "__module__", None) == "benchmark_import_check" for v in namespace.values()):
        failed.append("FAILED " + script + ": defines no function")
print("\\n".join(failed))  # nothing else may print: a script that measures at import is a failure too
"""


def test_every_benchmark_script_imports():
    scripts = sorted(str(p) for p in BENCHMARKS.glob("*.py"))
    assert len(scripts) >= 15
    out = subprocess.run([sys.executable, "-c", PROBE, str(BENCHMARKS), *scripts], capture_output=True, text=True,
                         timeout=300, check=True)
    assert out.stdout.strip() == "", out.stdout
