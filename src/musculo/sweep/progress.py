"""Progress of long jobs: one line on standard error every few seconds."""

from __future__ import annotations

import math
import sys
import time

__all__ = ["StderrProgress"]


class StderrProgress:
    """The default progress report: one line on standard error every ``every`` seconds.

    Called as ``progress(done, total)``; the first call only notes where the
    job starts (rows found in a results file do not count for the rate), each
    later one prints ``LABEL: done/total runs (x %), t s, about s left`` when
    ``every`` seconds have passed, and always at the end. ``say`` (a
    function of one line) replaces the stream, e.g. the reproduction's
    progress sink. With ``final`` false the end is printed only when an
    earlier line was: a short step (a sweep's preparing) stays silent.
    ``unit`` names what is counted (a chart counts points).

    Parameters
    ----------
    label : str, default "sweep"
        What the line starts with.
    every : float, default 5.0
        Least time between two lines, s.
    stream : file-like, optional
        Where the lines are printed (flushed each time); default
        ``sys.stderr`` as it is at each call.
    say : callable, optional
        A function of one line (str) that receives each line instead of the
        stream.
    final : bool, default True
        Whether the end is always printed; if False, only when an earlier
        line was.
    unit : str, default "runs"
        The name of what ``done`` and ``total`` count.
    """

    def __init__(
        self,
        label: str = "sweep",
        every: float = 5.0,
        stream=None,
        say=None,
        final: bool = True,
        unit: str = "runs",
    ):
        self.label = label
        self.unit = unit
        self.final = final
        self._printed = False
        self.every = every
        self.stream = stream
        self.say = say
        self._start = time.monotonic()
        self._last = -math.inf
        self._first_done: int | None = None

    def __call__(self, done: int, total: int) -> None:
        now = time.monotonic()
        if self._first_done is None:  # rows found in the file do not count for the rate
            self._first_done = done
            self._start = now
            self._last = now
            return
        if done < total and now - self._last < self.every:
            return
        if done >= total and not self.final and not self._printed and now - self._last < self.every:
            return
        self._last = now
        elapsed = now - self._start
        rate = (done - self._first_done) / elapsed if elapsed > 0 else 0.0
        eta = f", about {(total - done) / rate:.0f} s left" if rate > 0 and done < total else ""
        line = f"{self.label}: {done}/{total} {self.unit} ({100 * done / total:.0f} %), {elapsed:.1f} s{eta}"
        self._printed = True
        if self.say is not None:
            self.say(line)
        else:
            print(line, file=self.stream if self.stream is not None else sys.stderr, flush=True)
