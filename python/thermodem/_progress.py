"""Progress display for `simulate(..., progress=True)`: tqdm when installed, else a plain bar."""

from __future__ import annotations

import sys
import time
from typing import Any, Callable, Optional, TextIO

ProgressCallback = Callable[[int, int], None]


class _TextBar:
    """A one-line bar on stderr, redrawn at most every 0.1 s."""

    def __init__(self, stream: TextIO, desc: str) -> None:
        self.stream = stream
        self.desc = desc
        self.start = time.perf_counter()
        self.last = 0.0
        self.done = 0
        self.total = 0

    def update(self, done: int, total: int) -> None:
        self.done, self.total = done, total
        now = time.perf_counter()
        if now - self.last >= 0.1:
            self.last = now
            self._draw(now)

    def _draw(self, now: float) -> None:
        frac = min(self.done / self.total, 1.0) if self.total else 1.0
        width = 30
        filled = int(round(frac * width))
        bar = "#" * filled + "-" * (width - filled)
        self.stream.write(
            f"\r{self.desc}: [{bar}] {frac * 100:5.1f}% "
            f"{self.done}/{self.total} steps {now - self.start:6.1f} s"
        )
        self.stream.flush()

    def close(self, completed: bool) -> None:
        if completed:
            self.done = self.total
        self._draw(time.perf_counter())
        self.stream.write("\n")
        self.stream.flush()


class Progress:
    """A context manager that yields the callback `thermodem._core.run` calls.

    `spec` is False/None (no display), True (tqdm if importable, else a text bar on stderr) or
    a callable `f(steps_done, steps_total)`.
    """

    def __init__(self, spec: object, desc: str = "thermodem") -> None:
        self.spec = spec
        self.desc = desc
        self._bar: Any = None
        self._text: Optional[_TextBar] = None

    def __enter__(self) -> Optional[ProgressCallback]:
        spec = self.spec
        if spec is None or spec is False:
            return None
        if callable(spec):
            return spec  # type: ignore[return-value]
        if spec is not True:
            raise TypeError(f"progress: expected a bool or a callable, got {type(spec).__name__}")
        try:
            from tqdm.auto import tqdm
        except ImportError:
            self._text = _TextBar(sys.stderr, self.desc)
            return self._text.update

        def update(done: int, total: int) -> None:
            # Created on the first call, which comes with the step count.
            if self._bar is None:
                self._bar = tqdm(total=total, unit="step", desc=self.desc, dynamic_ncols=True)
            bar = self._bar
            if bar.total != total:
                bar.total = total
            bar.update(done - bar.n)

        return update

    def __exit__(self, exc_type: object, exc: object, tb: object) -> None:
        completed = exc_type is None
        if self._bar is not None:
            self._bar.close()  # type: ignore[attr-defined]
        if self._text is not None:
            self._text.close(completed)
