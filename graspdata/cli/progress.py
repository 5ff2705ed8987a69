"""The one progress display of every command: a bar on stderr that rewrites its line.

It is shown when stderr is a terminal; ``--progress`` / ``--no-progress`` or the environment
variable ``GRASPDATA_PROGRESS`` (1 / 0) decide otherwise, ``-q`` hides it. It never writes to
stdout, so ``--json`` output stays one JSON object.
"""

from __future__ import annotations

import os
import sys
import time

import click

#: environment variable that forces the bar on (1) or off (0) wherever stderr goes
ENV = "GRASPDATA_PROGRESS"
_WIDTH = 24
_EVERY_S = 0.1  # redraw at most this often (and always at the end)


def wanted(setting: bool | None) -> bool:
    """``setting`` (the flag) if given, else ``GRASPDATA_PROGRESS``, else whether stderr is a
    terminal."""
    if setting is not None:
        return setting
    env = os.environ.get(ENV, "").strip().lower()
    if env in ("1", "true", "yes", "on"):
        return True
    if env in ("0", "false", "no", "off"):
        return False
    return sys.stderr.isatty()


def _clock(seconds: float) -> str:
    m, s = divmod(int(seconds + 0.5), 60)
    h, m = divmod(m, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m}:{s:02d}"


def line(label: str, done: int, total: int, elapsed: float, first: int = 0) -> str:
    """``label [#####.....] done/total  pct  ETA``: ``elapsed`` seconds went on the items
    after ``first``; the ETA assumes that rate for the rest."""
    frac = min(max(done / total, 0.0), 1.0)
    fill = int(round(frac * _WIDTH))
    text = f"{label} [{'#' * fill}{'.' * (_WIDTH - fill)}] {done}/{total} {100 * frac:3.0f}%"
    if done >= total:
        return f"{text}  {_clock(elapsed)}"
    if done > first:
        return f"{text}  {_clock(elapsed * (total - done) / (done - first))} left"
    return text


class Bar:
    """A job's ``progress(done, total)`` callback, drawn as one line on stderr when ``show``.

    A call whose ``done`` is below the previous one starts a new bar (a new phase, a new
    epoch). ``transient``: a finished bar is wiped instead of kept. :meth:`echo` prints a
    line above the bar; :meth:`close` ends the bar's line.
    """

    def __init__(self, label: str, show: bool, transient: bool = False):
        self.label, self.show, self.transient = label, show, transient
        self._start = 0.0
        self._first = 0  # ``done`` of the bar's first call, when ``_start`` was taken
        self._drawn_at = 0.0
        self._last = -1
        self._width = 0  # characters of the line on screen, 0 when none

    def __call__(self, done: int, total: int) -> None:
        if not self.show or total <= 0:
            return
        now = time.monotonic()
        if done < self._last or self._last < 0:
            self._end()
            self._start, self._first = now, done
        self._last = done
        if done < total and self._width and now - self._drawn_at < _EVERY_S:
            return
        self._drawn_at = now
        text = line(self.label, done, total, now - self._start, self._first)
        click.echo("\r" + text.ljust(self._width), nl=False, err=True)
        self._width = len(text)
        if done >= total:
            self._end()
            self._last = total

    def echo(self, message: str) -> None:
        """``message`` on stderr, on its own line above the bar."""
        self._wipe()
        click.echo(message, err=True)

    def close(self) -> None:
        """End the line of a bar still on screen."""
        self._end()

    def _wipe(self) -> None:
        if self._width:
            click.echo("\r" + " " * self._width + "\r", nl=False, err=True)
            self._width = 0

    def _end(self) -> None:
        if not self._width:
            return
        if self.transient:
            self._wipe()
        else:
            click.echo(err=True)
            self._width = 0
