"""SIGINT and SIGTERM as an exception, so that long commands clean up (their worker processes,
their partial files) on every exit path, and exit 130 or 143."""

from __future__ import annotations

import contextlib
import signal
import threading


class Interrupted(BaseException):  # noqa: N818 - like KeyboardInterrupt, not an error
    """A SIGINT or SIGTERM arrived (not caught by ``except Exception``); ``code`` is the
    shell's exit code for it (128 + signal: 130, 143)."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum
        self.code = 128 + signum


@contextlib.contextmanager
def interrupts_raise():
    """In the block, the first SIGINT or SIGTERM raises :class:`Interrupted` where the main
    thread is; later ones are ignored (the cleanup is under way) until the block is left. Off
    the main thread, nothing changes."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    fired: list[int] = []

    def handler(signum, frame):
        if not fired:
            fired.append(signum)
            raise Interrupted(signum)

    old = {sig: signal.signal(sig, handler) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, previous in old.items():
            signal.signal(sig, previous)
