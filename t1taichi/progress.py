"""Progress: a live bar on a terminal, a few lines in a log.

On a terminal (the stream is a TTY) :class:`PhaseProgress` draws a tqdm bar in simulated time;
anywhere else (a log file, a pipe, CI) it writes one line per tenth of the phase, so a log of a
long run holds about ten lines per phase instead of thousands of bar updates.  The rate it shows
(steps per second of wall time) is counted from the end of the phase's first batch of steps, so
it excludes the compilation of the kernels, which happens in that batch.  :class:`CountProgress`
does the same for a count of things (movie frames, analysed frames, sweep points).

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

import math
import sys
import time
from typing import TextIO

__all__ = ["PhaseProgress", "CountProgress"]

#: Outside a terminal, a line each time the phase passes another tenth.
LOG_FRACTION = 0.1


class _Lines:
    """What both kinds of progress share: the stream, the tqdm bar on a TTY (``_bar``), and
    outside one the tenths already written (:meth:`_tenth_passed`)."""

    def __init__(self, stream: TextIO | None, done: float = 0.0):
        self.stream = stream if stream is not None else sys.stderr
        self._t0 = time.perf_counter()
        self._next_line = (math.floor(done / LOG_FRACTION + 1e-9) + 1) * LOG_FRACTION
        self._bar = None
        self._rate_from: tuple[int, float] | None = None   # (count, time) at the first update

    def _mark(self, count: int) -> None:
        """Start the rate at the first update (what came before it is left out)."""
        if self._rate_from is None:
            self._rate_from = (count, time.perf_counter())

    def rate(self, count: int) -> float | None:
        """Counted per second since the first update (``None`` before a second): steps per
        second for a phase, from the end of its first batch, where compiling happens."""
        if self._rate_from is None:
            return None
        count0, t0 = self._rate_from
        elapsed = time.perf_counter() - t0
        return (count - count0) / elapsed if elapsed > 0 and count > count0 else None

    def _tty(self) -> bool:
        isatty = getattr(self.stream, "isatty", None)
        return isatty is not None and bool(isatty())

    def _tenth_passed(self, done: float) -> bool:
        """Whether the fraction ``done`` passed another tenth since the last line."""
        if done + 1e-9 < self._next_line:
            return False
        while self._next_line <= done + 1e-9:
            self._next_line += LOG_FRACTION
        return True

    def _write(self, line: str) -> None:
        self.stream.write(line + "\n")
        self.stream.flush()

    def close(self) -> None:
        """Finish the bar (a no-op for lines)."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class PhaseProgress(_Lines):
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
        super().__init__(stream)
        self.label = label
        self.total_t = float(total_t)
        if self._tty():
            from tqdm.auto import tqdm

            self._bar = tqdm(total=round(self.total_t, 6), unit="t*", desc=label,
                             dynamic_ncols=True, file=self.stream,
                             bar_format="{desc}: {percentage:3.0f}%|{bar}| t={n:.1f}/{total:.1f}"
                                        " t* [{elapsed}<{remaining}, {postfix}]")

    def update(self, t: float, step: int) -> None:
        """Report that the phase has run ``t`` (t*, from its start) and is at ``step``."""
        self._mark(step)
        rate = self.rate(step)
        rate_text = f", {rate:,.0f} steps/s" if rate is not None else ""
        if self._bar is not None:
            self._bar.n = round(t, 6)
            self._bar.set_postfix_str(rate_text[2:], refresh=False)
            self._bar.refresh()
            return
        done = t / self.total_t if self.total_t > 0 else 1.0
        if self._tenth_passed(done):
            elapsed = time.perf_counter() - self._t0
            self._write(f"{self.label}: {100 * min(done, 1.0):3.0f}% t={t:.1f}/"
                        f"{self.total_t:.1f} t* {elapsed:.1f} s{rate_text}")


class CountProgress(_Lines):
    """Progress over ``total`` things: a tqdm bar on a terminal, a line per tenth elsewhere.

    The rate a line shows counts from the first thing done (what precedes it, such as
    compiling kernels or starting workers, is left out).

    Parameters
    ----------
    label : str
        What is counted, shown first ("render (raster)", "analyze", a sweep's name).
    total : int
        Things to do.
    unit : str
        Their name ("frame", "pt").
    initial : int
        Things already done (a resumed sweep).
    stream : file-like, optional
        Default ``sys.stderr``.

    Examples
    --------
    >>> import io
    >>> log = io.StringIO()
    >>> with CountProgress("render", total=50, unit="frame", stream=log) as bar:
    ...     for _ in range(50):
    ...         bar.update()
    >>> len(log.getvalue().splitlines())
    10
    """

    def __init__(self, label: str, total: int, unit: str, initial: int = 0,
                 stream: TextIO | None = None):
        self.label, self.total, self.unit = label, int(total), unit
        self.n = int(initial)
        super().__init__(stream, done=self._fraction())
        self._postfix = ""
        if self._tty():
            from tqdm.auto import tqdm

            self._bar = tqdm(total=self.total, initial=self.n, unit=unit, desc=label,
                             dynamic_ncols=True, file=self.stream)

    def _fraction(self) -> float:
        return self.n / self.total if self.total > 0 else 1.0

    def set_postfix_str(self, text: str, refresh: bool = False) -> None:
        """Text shown after the count (on the bar, or on the next line)."""
        self._postfix = text
        if self._bar is not None:
            self._bar.set_postfix_str(text, refresh=refresh)

    def update(self, n: int = 1) -> None:
        """``n`` more things done."""
        self.n += int(n)
        self._mark(self.n)
        if self._bar is not None:
            self._bar.update(n)
            return
        done = self._fraction()
        if self._tenth_passed(done):
            rate = self.rate(self.n)
            rate_text = f", {rate:,.1f} {self.unit}/s" if rate is not None else ""
            post = f", {self._postfix}" if self._postfix else ""
            self._write(f"{self.label}: {100 * min(done, 1.0):3.0f}% {self.n}/{self.total} "
                        f"{self.unit} {time.perf_counter() - self._t0:.1f} s{rate_text}{post}")
