"""Draw the report's figures on two cores: this process and one helper process beside it.

Drawing (matplotlib's Agg rasteriser, :func:`mcloads.reports.figures.render`) is most of
a report's time, and no figure's drawing depends on another's. A :class:`FigureDrawer`
hands a finished figure to a helper process whenever the helper is idle, and draws it
here otherwise, while this process goes on building the next figures: both cores draw
(the default report of 2,000 cases: 22 s -> 12 s for its 45 figures). The helper is
spawned (it shares no state with this process); it receives the ``Figure`` object,
pickled in memory between our own two processes (nothing is read from a file), and
returns the PNG bytes and pixels this process would have drawn (tested bit for bit). At
most :data:`QUEUED` figures are at the helper, which receives on a thread of its own, so
neither side waits on the other's full pipe. If the helper cannot start, dies or stalls,
its figures are drawn here: the report is the same, only slower.
"""

from __future__ import annotations

import os
import pickle
import sys

from . import figures as F

TIMEOUT_S = 300.0
"""The longest wait for the helper's figure before it is drawn here instead."""
QUEUED = 2
"""Figures at the helper at most (one drawn, one waiting): beyond, this process draws."""


def _serve(conn) -> None:
    """The helper: draw each figure sent, in order, until an empty message (or a closed
    pipe). A thread receives while the figures are drawn, so a sender is never blocked
    by a helper that is itself sending."""
    import queue
    import threading

    inbox: queue.Queue = queue.Queue()

    def receive():
        while True:
            try:
                blob = conn.recv_bytes()
            except (EOFError, OSError):
                blob = b""
            inbox.put(blob)
            if not blob:
                return

    threading.Thread(target=receive, daemon=True).start()
    while True:
        blob = inbox.get()
        if not blob:
            return
        fig, html, pdf = pickle.loads(blob)
        F.FigureCanvasAgg(fig)        # a figure arrives without its canvas
        conn.send(F.render(fig, html, pdf))


def helper_wanted() -> bool:
    """A helper pays off where a second core exists; ``MCLOADS_REPORT_WORKERS=0`` turns it
    off (``1`` on). A script read from stdin cannot start one (the spawned process must
    import the main module from its file)."""
    setting = os.environ.get("MCLOADS_REPORT_WORKERS", "").strip()
    if setting in ("0", "1"):
        return setting == "1"
    main = getattr(sys.modules.get("__main__"), "__file__", None)
    if main is not None and not os.path.exists(main):
        return False
    return (os.cpu_count() or 1) >= 2


class FigureDrawer:
    """Draws the figures of :class:`~mcloads.reports.document.Fig` blocks; :meth:`finish`
    waits for the last one. Use as ``submit`` per figure, then ``finish`` (always)."""

    def __init__(self, html: bool, pdf: bool, helper: bool | None = None):
        self.html, self.pdf = html, pdf
        self._conn = self._proc = None
        self._sent: list = []              # (block, figure) at the helper, in order
        self.drawn_by_helper = 0
        if helper if helper is not None else helper_wanted():
            try:
                import multiprocessing

                ctx = multiprocessing.get_context("spawn")
                self._conn, child = ctx.Pipe()
                self._proc = ctx.Process(target=_serve, args=(child,), daemon=True,
                                         name="mcloads-report-drawer")
                self._proc.start()
                child.close()
            except Exception:  # no helper here: every figure is drawn in this process
                self._close()

    def _draw_here(self, block, fig) -> None:
        block.png, block.rgba = F.render(fig, self.html, self.pdf)

    def _collect(self, wait: bool) -> None:
        """Take the helper's finished figures (``wait``: all of them)."""
        while self._sent:
            block, fig = self._sent[0]
            try:
                ready = self._conn.poll(TIMEOUT_S if wait else 0)
                if not ready and not wait:
                    return
                if not ready:
                    raise TimeoutError("report drawer helper stalled")
                block.png, block.rgba = self._conn.recv()
                self._sent.pop(0)
                self.drawn_by_helper += 1
                F.discard(fig)
            except Exception:  # a dead or stalled helper: its figures drawn here
                left, self._sent = self._sent, []
                self._close()
                for b, f in left:
                    self._draw_here(b, f)

    def submit(self, block, fig) -> None:
        """Draw ``fig`` into ``block``: at the helper when it has room, else here."""
        self._collect(wait=False)
        if self._conn is not None and len(self._sent) < QUEUED:
            try:
                self._conn.send_bytes(pickle.dumps((fig, self.html, self.pdf),
                                                   protocol=pickle.HIGHEST_PROTOCOL))
                self._sent.append((block, fig))
                return
            except Exception:
                left, self._sent = self._sent, []
                self._close()
                for b, f in left:
                    self._draw_here(b, f)
        self._draw_here(block, fig)

    def finish(self) -> None:
        """Collect the helper's last figure and stop the helper."""
        self._collect(wait=True)
        self._close()

    def _close(self) -> None:
        conn, proc = self._conn, self._proc
        self._conn = self._proc = None
        if conn is not None:
            try:
                conn.send_bytes(b"")
            except Exception:
                pass
            conn.close()
        if proc is not None:
            proc.join(timeout=5)
            if proc.is_alive():
                proc.terminate()
                proc.join(timeout=5)
