"""The bench's progress bar on stderr."""
from __future__ import annotations

import math
import sys
import time


class Progress:
    """A plain-text progress bar on stderr (a line per step when stderr is not a terminal)."""

    def __init__(self, total: int, stream=None, width: int = 24):
        self.total = max(int(total), 1)
        self.stream = stream or sys.stderr
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.width = width
        self.done = 0
        self.t0 = time.perf_counter()
        self._shown = 0

    def _line(self, label: str) -> str:
        frac = min(self.done / self.total, 1.0)
        fill = int(round(frac * self.width))
        elapsed = time.perf_counter() - self.t0
        eta = elapsed / self.done * (self.total - self.done) if self.done else float("nan")
        eta_text = "?" if math.isnan(eta) else f"{eta:.0f}s"
        return f"bench [{'#' * fill}{'.' * (self.width - fill)}] {self.done}/{self.total} {elapsed:.0f}s, eta {eta_text}  {label}"

    def show(self, label: str):
        """What is running now (terminal only: a log gets one line per finished step)."""
        if self.tty:
            self._write(self._line(label))

    def advance(self, label: str):
        self.done += 1
        if self.tty:
            self._write(self._line(label))
        else:
            self.stream.write(self._line(label) + "\n")
            self.stream.flush()

    def _write(self, line: str):
        line = line[:150]
        self.stream.write("\r" + line + " " * max(self._shown - len(line), 0))
        self.stream.flush()
        self._shown = len(line)

    def close(self):
        if self.tty and self._shown:
            self.stream.write("\n")
            self.stream.flush()
