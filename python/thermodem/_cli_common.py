"""What the command line's modules share: the user-error type, one-line error messages and the
argument types of steps and times. A leaf: it imports nothing from the package, so library
modules (sweep, stress, bench) use it without importing `cli`."""

from __future__ import annotations

import argparse
import contextlib
import signal
import threading
from typing import Iterator, Optional


class UserError(Exception):
    """An error of the command line's own (e.g. matplotlib missing for --plot): `thermodem`
    prints it on one line and exits 1."""


class Terminated(KeyboardInterrupt):
    """SIGTERM (what `timeout` and batch schedulers send) arrived: it stops a run as Ctrl-C
    does, at the next batch of steps, and its MCAP log is closed with an `error` record.
    `thermodem` then exits 143."""


def _raise_terminated(signum: int, frame: object) -> None:
    raise Terminated("SIGTERM")


@contextlib.contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """While the block runs, SIGTERM raises `Terminated` (a KeyboardInterrupt) in the main
    thread instead of killing the process, so a logged run closes its file. Only when SIGTERM
    has its default action and this is the main thread; the default comes back afterwards."""
    if (threading.current_thread() is not threading.main_thread()
            or signal.getsignal(signal.SIGTERM) is not signal.SIG_DFL):
        yield
        return
    signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)


def one_line(err: BaseException) -> str:
    """An error message on one line. TOML parse errors come as a header, a source snippet
    with a caret line, and the message; keep the header, the message and the source line."""
    lines = [ln.rstrip() for ln in str(err).splitlines() if ln.strip()]
    if len(lines) <= 1:
        return lines[0].strip() if lines else type(err).__name__
    snippet = [k for k, ln in enumerate(lines) if "|" in ln]
    if not snippet:
        return "; ".join(ln.strip() for ln in lines)
    head = "; ".join(ln.strip() for ln in lines[: snippet[0]])
    message = "; ".join(ln.strip() for ln in lines[snippet[-1] + 1 :])
    source = [
        ln.split("|", 1)[1].strip()
        for ln in (lines[k] for k in snippet)
        if ln.split("|", 1)[1].strip().strip("^")
    ]
    out = f"{head}: {message}" if message else head
    return out + (f" (at `{source[0]}`)" if source else "")


def dt_arg(text: str) -> Optional[float]:
    """argparse type of --dt: a step in seconds, or 'auto' (None)."""
    if text.strip().lower() == "auto":
        return None
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected a step in seconds (e.g. 1e-9) or 'auto', got {text!r}"
        ) from None


def seconds_arg(text: str) -> float:
    """argparse type of a time in seconds (--t-end)."""
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a time in seconds, got {text!r}") from None
