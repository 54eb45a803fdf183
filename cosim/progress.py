"""Progress of long work on stderr: tqdm's bar on a terminal, a plain line now and then anywhere else.

Redirected to a CI log, `nohup` or a pipe, a bar would be a stream of carriage returns (or, as tqdm
does by default there, nothing at all until the end), so a headless study of twenty minutes said
nothing until it was over. Off a terminal `progress_bar` prints one line every `interval_s` (and a
last one at the end) with what a bar shows: done of total, failed, elapsed time and the ETA of what
is left at this run's own rate (work already done when it started, a resumed store, does not count).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Iterable, Iterator
from typing import IO, Any, TypeVar

T = TypeVar("T")
LINE_INTERVAL_S = 30.0


def _hms(seconds: float) -> str:
    seconds = int(round(seconds))
    h, rest = divmod(seconds, 3600)
    m, s = divmod(rest, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m}:{s:02d}"


class LineProgress:
    """The bar's figures as a line every ``interval_s`` seconds, and at the end (`close`)."""

    def __init__(self, total: int, initial: int = 0, desc: str = "", unit: str = "it",
                 interval_s: float = LINE_INTERVAL_S, file: IO[str] | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.total, self.n, self.desc, self.unit = total, initial, desc, unit
        self._initial, self._interval, self._file, self._clock = initial, interval_s, file, clock
        self._t0 = self._last = clock()
        self._postfix: dict[str, Any] = {}
        self._printed_at: int | None = None

    def set_postfix(self, refresh: bool = False, **values: Any) -> None:
        self._postfix = values

    def update(self, n: int = 1) -> None:
        self.n += n
        now = self._clock()
        if now - self._last >= self._interval:
            self._line(now)

    def close(self) -> None:
        if self._printed_at != self.n and self.n > self._initial:
            self._line(self._clock())

    def _line(self, now: float) -> None:
        self._last, self._printed_at = now, self.n
        elapsed = now - self._t0
        new = self.n - self._initial
        pct = f" ({100.0 * self.n / self.total:.0f} %)" if self.total else ""
        extra = "".join(f", {k} {v}" for k, v in self._postfix.items())
        left = self.total - self.n
        eta = _hms(left * elapsed / new) if new > 0 and elapsed > 0 else "?"
        print(f"{self.desc}: {self.n}/{self.total} {self.unit}s{pct}{extra}, {_hms(elapsed)} elapsed, "
              f"ETA {eta if left else '0:00'}", file=self._file or sys.stderr, flush=True)


def progress_bar(total: int, initial: int = 0, desc: str = "", unit: str = "it", postfix: dict | None = None,
                 leave: bool = True, interval_s: float = LINE_INTERVAL_S):
    """A tqdm bar on a terminal's stderr, else a `LineProgress`; both take `update`, `set_postfix`, `close`."""
    if sys.stderr is not None and sys.stderr.isatty():
        from tqdm import tqdm

        bar = tqdm(total=total, initial=initial, desc=desc, file=sys.stderr, unit=unit, dynamic_ncols=True,
                   leave=leave)
    else:
        bar = LineProgress(total, initial, desc, unit, interval_s)
    if postfix:
        bar.set_postfix(refresh=False, **postfix)
    return bar


def progress(items: Iterable[T], total: int, desc: str, unit: str = "it", disable: bool = False) -> Iterator[T]:
    """Iterate ``items`` showing progress (nothing when ``disable``)."""
    if disable:
        yield from items
        return
    bar = progress_bar(total, desc=desc, unit=unit, leave=False)
    try:
        for item in items:
            yield item
            bar.update()
    finally:
        bar.close()
