"""Long work off a terminal prints a progress line every interval and at the end (the bar's figures)."""

from __future__ import annotations

import io

from cosim.progress import LineProgress


class Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def test_a_line_every_interval_and_at_the_end_with_the_eta_of_this_run():
    clock, out = Clock(), io.StringIO()
    bar = LineProgress(total=10, initial=2, desc="cells", unit="cell", interval_s=30.0, file=out, clock=clock)
    bar.set_postfix(failed=0)
    for t in (10.0, 20.0):  # 2 cells in 20 s: no line before the interval
        clock.t = t
        bar.update()
    assert out.getvalue() == ""
    clock.t = 30.0
    bar.set_postfix(failed=1)
    bar.update()  # 5 of 10, 3 new cells in 30 s: 5 left at 10 s each
    assert out.getvalue().splitlines() == ["cells: 5/10 cells (50 %), failed 1, 0:30 elapsed, ETA 0:50"]
    clock.t = 40.0
    bar.update()
    assert len(out.getvalue().splitlines()) == 1  # 10 s after the last line
    bar.close()  # the end always says where it stopped
    assert out.getvalue().splitlines()[-1] == "cells: 6/10 cells (60 %), failed 1, 0:40 elapsed, ETA 0:40"
    bar.close()
    assert len(out.getvalue().splitlines()) == 2  # nothing new since: no second end line


def test_nothing_done_prints_nothing_and_hours_show():
    clock, out = Clock(), io.StringIO()
    LineProgress(total=4, initial=4, file=out, clock=clock).close()  # a resumed store with nothing to do
    assert out.getvalue() == ""
    bar = LineProgress(total=3, desc="x", file=out, clock=clock, interval_s=60.0)
    clock.t = 4000.0
    bar.update()
    assert out.getvalue().splitlines() == ["x: 1/3 its (33 %), 1:06:40 elapsed, ETA 2:13:20"]


def test_a_headless_batch_prints_its_progress(tmp_path, capsys):
    """Through `cosim batch` off a terminal (pytest's captured stderr): the last line says every cell is done."""
    from pathlib import Path

    from cosim.cli import main

    root = Path(__file__).resolve().parents[1]
    study = tmp_path / "s.yaml"
    study.write_text(f"""name: tiny
scenarios: [{root / 'scenarios/paper/nominal.yaml'}]
set: {{steps: 20}}
variants:
  pid: {{controller.kind: pid}}
  mpc: {{controller.kind: mpc}}
""")
    assert main(["batch", str(study), "--out", str(tmp_path / "o"), "--workers", "1"]) == 0
    lines = [ln for ln in capsys.readouterr().err.splitlines() if " cells (" in ln]
    assert lines and lines[-1].split(",")[0].endswith("2/2 cells (100 %)") and "ETA 0:00" in lines[-1]
