"""Progress of a simulation phase: a live bar on a terminal, a few lines in a log.

On a terminal (the stream is a TTY) :class:`PhaseProgress` draws a tqdm bar in simulated time;
anywhere else (a log file, a pipe, CI) it writes one line per tenth of the phase, so a log of a
long run holds about ten lines per phase instead of thousands of bar updates.  The rate it shows
(steps per second of wall time) is counted from the end of the phase's first batch of steps, so
it excludes the compilation of the kernels, which happens in that batch.

Examples
--------
>>> import io
>>> log = io.StringIO()
>>> bar = PhaseProgress("pull", total_t=10.0, stream=log)
>>> for i in range(1, 11):
...     bar.update(t=float(i), step=100 * i)
>>> bar.close()
>>> len(log.getvalue().splitlines())
10
"""

from __future__ import annotations

import sys
import time
from typing import TextIO

__all__ = ["PhaseProgress"]

#: Outside a terminal, a line each time the phase passes another tenth.
LOG_FRACTION = 0.1


class PhaseProgress:
    """Progress of one phase of ``total_t`` simulated time.

    Parameters
    ----------
    label : str
        Name of the phase ("pull", "active").
    total_t : float
        Simulated time the phase runs for (t*).
    stream : file-like, optional
        Where to write (default ``sys.stderr``); a TTY gets a live bar, anything else lines.
    """

    def __init__(self, label: str, total_t: float, stream: TextIO | None = None):
        self.label = label
        self.total_t = float(total_t)
        self.stream = stream if stream is not None else sys.stderr
        self._t0 = time.perf_counter()
        self._rate_from: tuple[int, float] | None = None   # (step, time) after the first batch
        self._next_line = LOG_FRACTION
        self._bar = None
        isatty = getattr(self.stream, "isatty", None)
        if isatty is not None and isatty():
            from tqdm.auto import tqdm

            self._bar = tqdm(total=round(self.total_t, 6), unit="t*", desc=label,
                             dynamic_ncols=True, file=self.stream,
                             bar_format="{desc}: {percentage:3.0f}%|{bar}| t={n:.1f}/{total:.1f}"
                                        " t* [{elapsed}<{remaining}, {postfix}]")

    def rate(self, step: int) -> float | None:
        """Steps per second since the end of the first batch (``None`` before a second)."""
        if self._rate_from is None:
            return None
        step0, t0 = self._rate_from
        elapsed = time.perf_counter() - t0
        return (step - step0) / elapsed if elapsed > 0 and step > step0 else None

    def update(self, t: float, step: int) -> None:
        """Report that the phase has run ``t`` (t*, from its start) and is at ``step``."""
        if self._rate_from is None:
            self._rate_from = (step, time.perf_counter())
        rate = self.rate(step)
        rate_text = f", {rate:,.0f} steps/s" if rate is not None else ""
        if self._bar is not None:
            self._bar.n = round(t, 6)
            self._bar.set_postfix_str(rate_text[2:], refresh=False)
            self._bar.refresh()
            return
        done = t / self.total_t if self.total_t > 0 else 1.0
        if done + 1e-9 < self._next_line:
            return
        while self._next_line <= done + 1e-9:
            self._next_line += LOG_FRACTION
        elapsed = time.perf_counter() - self._t0
        self.stream.write(f"{self.label}: {100 * min(done, 1.0):3.0f}% t={t:.1f}/"
                          f"{self.total_t:.1f} t* {elapsed:.1f} s{rate_text}\n")
        self.stream.flush()

    def close(self) -> None:
        """Finish the bar (a no-op for lines)."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None
