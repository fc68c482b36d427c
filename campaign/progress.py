"""The phase reporter of ``mcloads run`` / ``stats`` / ``report``: live progress and timings.

A run goes through phases (:data:`PHASES`): building models, starting Dask workers (or
connecting to a scheduler), cases, statistics, governing reruns, HTML report, PDF report.
:class:`PhaseReporter` shows the current one and, at the end, a timing summary of every
phase that ran::

    mcloads: timing: models 3.1 s, workers 4.0 s, cases 41.2 s, statistics 8.3 s, reruns 6.0 s, HTML 5.1 s, PDF 4.4 s, total 72.1 s

Modes (``mode``):

``"auto"``
    ``"tty"`` when the stream is a terminal, else ``"lines"``.
``"tty"``
    a single line redrawn in place (``\\r``) while a phase runs; the finished phase's line
    stays (ended by a newline), so the terminal keeps one line per phase.
``"lines"``
    plain lines (CI, ``nohup``, pipes): at the start and end of each phase and, within a
    phase, at most every ``interval_s`` seconds (never one line per batch).
``"json"``
    one JSON object per line and update: ``{"phase", "label", "state", "done", "total",
    "failed", "elapsed_s", "rate", "eta_s"}`` (``state``: start, update, end), then a final
    ``{"phase": "summary", "timings": {...}, "total_s": ...}``.
``"quiet"``
    nothing (no progress, no timing summary).

Phases may repeat (a scheduler connection before and after the model build): their times
add up. Nothing here touches a result: it only reads a clock and writes to the stream.
"""

from __future__ import annotations

import json
import math
import sys
import time

#: phase key -> label shown while it runs (the keys name the phases in the timing summary)
PHASES = {
    "models": "building models",
    "workers": "starting Dask workers",
    "cases": "cases",
    "statistics": "statistics",
    "reruns": "governing reruns",
    "HTML": "HTML report",
    "PDF": "PDF report",
}
MODES = ("auto", "tty", "lines", "json", "quiet")
_UNITS = {"cases": "cases", "statistics": "steps", "reruns": "cases"}


def fmt_eta(seconds: float) -> str:
    if seconds is None or seconds != seconds or math.isinf(seconds):
        return "--:--"
    seconds = int(round(seconds))
    h, rem = divmod(seconds, 3600)
    m, s = divmod(rem, 60)
    return f"{h:d}:{m:02d}:{s:02d}" if h else f"{m:02d}:{s:02d}"


class PhaseReporter:
    """Progress of the phases of a command on ``stream`` (default stderr); see the module.

    ``phase(key, total=None, label=None, done=0)`` starts a phase (ending the current one),
    ``update(done=None, advance=0, failed=None, total=None)`` reports within it,
    ``note(text)`` writes a line for the user, ``end()`` ends it, ``summary()`` ends the
    last one and writes the timing line. ``timings`` holds the seconds per phase key (in
    first-start order).
    """

    def __init__(self, stream=None, mode: str = "auto", interval_s: float = 10.0,
                 clock=time.monotonic):
        if mode not in MODES:
            raise ValueError(f"mode {mode!r}: one of {MODES}")
        self.stream = stream if stream is not None else sys.stderr
        if mode == "auto":
            tty = hasattr(self.stream, "isatty") and bool(self.stream.isatty())
            mode = "tty" if tty else "lines"
        self.mode = mode
        self.interval = float(interval_s)
        self.clock = clock
        self.t0 = clock()
        self.timings: dict[str, float] = {}
        self.key: str | None = None
        self.label = ""
        self.done = 0
        self.start_done = 0
        self.total: int | None = None
        self.failed = 0
        self.t_phase = self.t0
        self.last_line = None  # when the last plain line was written (lines mode)
        self._width = 0  # length of the line drawn in place (tty mode)
        self._summarised = False

    # --- phases ----------------------------------------------------------------------
    def phase(self, key: str, total: int | None = None, label: str | None = None,
              done: int = 0) -> None:
        """Start phase ``key`` (a key of :data:`PHASES` or any short name)."""
        if self.key is not None:
            if self.key == key and label in (None, self.label):
                if total is not None:
                    self.total = total
                return  # already running: continue it
            self.end()
        self.key, self.label = key, label or PHASES.get(key, key)
        self.total, self.done, self.start_done, self.failed = total, done, done, 0
        self.t_phase = self.clock()
        self.timings.setdefault(key, 0.0)
        self.last_line = self.t_phase
        self._emit("start")

    def update(self, done: int | None = None, advance: int = 0, failed: int | None = None,
               total: int | None = None) -> None:
        """Progress within the current phase: ``done`` (absolute) or ``advance`` (more)."""
        if self.key is None:
            return
        if total is not None:
            self.total = total
        self.done = (self.done + advance) if done is None else done
        if failed is not None:
            self.failed = failed
        now = self.clock()
        if self.mode == "lines":
            if now - self.last_line < self.interval:
                return
            self.last_line = now
        self._emit("update", now)

    def end(self) -> None:
        """End the current phase (its time is added to :attr:`timings`)."""
        if self.key is None:
            return
        now = self.clock()
        self._emit("end", now)
        self.timings[self.key] = self.timings.get(self.key, 0.0) + (now - self.t_phase)
        self.key = None

    def note(self, text: str) -> None:
        """A one-off line for the user while a phase runs (e.g. the batch size made smaller
        to fit the memory): its own line in every mode but quiet (json: ``{"phase":
        "note", "text": ...}``); in tty mode the phase's line is drawn again below it."""
        if self.mode == "quiet":
            return
        if self.mode == "json":
            self._write(json.dumps({"phase": "note", "text": text}) + "\n")
            return
        redraw = self.mode == "tty" and self._width > 0
        self.clear()
        self._write(text + "\n")
        if redraw and self.key is not None:
            self._emit("update")

    def callback(self, key: str, label: str | None = None):
        """``f(done, total)``: a plain callback starting/updating phase ``key`` (for code that
        imports nothing of ours, e.g. the statistics)."""
        def report(done, total=None):
            if self.key != key:
                self.phase(key, total=total, label=label)
            self.update(done=int(done), total=total)
        return report

    def summary(self) -> str:
        """End the last phase; write (and return) the timing summary line, once."""
        self.end()
        total = self.clock() - self.t0
        parts = [f"{k} {v:.1f} s" for k, v in self.timings.items()]
        line = "mcloads: timing: " + ", ".join(parts + [f"total {total:.1f} s"])
        if not self._summarised:
            self._summarised = True
            if self.mode == "json":
                self._write(json.dumps({"phase": "summary", "timings": {
                    k: round(v, 3) for k, v in self.timings.items()},
                    "total_s": round(total, 3)}) + "\n")
            elif self.mode != "quiet":
                self._write(line + "\n")
        return line

    def clear(self) -> None:
        """Erase the line drawn in place (tty) before other output is printed."""
        if self.mode == "tty" and self._width:
            self._write("\r" + " " * self._width + "\r")
            self._width = 0

    # --- output ----------------------------------------------------------------------
    def _numbers(self, now: float):
        elapsed = now - self.t_phase
        n = self.done - self.start_done
        rate = n / elapsed if elapsed > 0 and n > 0 else 0.0
        eta = ((self.total - self.done) / rate if rate > 0 and self.total is not None
               else float("nan"))
        return elapsed, rate, eta

    def _text(self, state: str, now: float) -> str:
        elapsed, rate, eta = self._numbers(now)
        unit = _UNITS.get(self.key, "")
        head = f"mcloads: {self.label}"
        count = ""
        if self.total is not None:
            count = f" {self.done}/{self.total}" + (f" {unit}" if unit else "")
        if state == "start":
            return head + count + " ..."
        if state == "end":
            tail = f" done in {elapsed:.1f} s"
            if self.total is not None and self.key in ("cases", "reruns") and elapsed > 0:
                tail += f" ({rate:.1f} {unit}/s)"
        else:
            tail = f", {elapsed:.0f} s"
            if rate > 0:
                tail = f", {rate:.1f} {unit or 'steps'}/s, ETA {fmt_eta(eta)}"
        if self.key == "cases" and (self.failed or state == "end"):
            tail += f", {self.failed} failed"
        return head + count + tail

    def _emit(self, state: str, now: float | None = None) -> None:
        now = self.clock() if now is None else now
        if self.mode == "quiet":
            return
        if self.mode == "json":
            elapsed, rate, eta = self._numbers(now)
            rec = {"phase": self.key, "label": self.label, "state": state, "done": self.done,
                   "total": self.total, "failed": self.failed, "elapsed_s": round(elapsed, 3),
                   "rate": round(rate, 4), "eta_s": None if eta != eta else round(eta, 1)}
            self._write(json.dumps(rec) + "\n")
            return
        text = self._text(state, now)
        if self.mode == "lines":
            self._write(text + "\n")
            return
        pad = max(0, self._width - len(text))
        self._write("\r" + text + " " * pad + ("\n" if state == "end" else ""))
        self._width = 0 if state == "end" else len(text)

    def _write(self, text: str) -> None:
        try:
            self.stream.write(text)
            self.stream.flush()
        except (OSError, ValueError):  # a closed pipe never ends a run
            pass


class NullReporter(PhaseReporter):
    """Reports nothing (library calls, tests): :class:`PhaseReporter` in ``quiet`` mode."""

    def __init__(self):
        super().__init__(stream=None, mode="quiet")
