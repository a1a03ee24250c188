"""SIGINT and SIGTERM as an exception, so that long commands clean up (their worker processes,
their partial files) on every exit path, and exit 130 or 143."""

from __future__ import annotations

import contextlib
import importlib.util
import signal
import sys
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


_SIGINTS: list[int] = []


_MASKED = [0, False]  # pydrake imports under way, a SIGINT deferred to their end


def _remember_sigint(signum, frame):
    _SIGINTS.append(signum)
    if _MASKED[0]:  # arrived just before the mask: raised once the import is done
        _MASKED[1] = True
        return
    raise KeyboardInterrupt


@contextlib.contextmanager
def _sigint_blocked():
    old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    _MASKED[0] += 1
    try:
        yield
    finally:
        _MASKED[0] -= 1
        signal.pthread_sigmask(signal.SIG_SETMASK, old)
    if not _MASKED[0] and _MASKED[1]:
        _MASKED[1] = False
        raise KeyboardInterrupt


class _SigintAfterImport:
    """A meta-path finder for ``pydrake`` and its modules: each is executed with SIGINT
    blocked, so a Ctrl-C during it arrives once it is imported. Interrupted inside, pydrake's
    C++ start-up (``pydrake.common``) prints its own stack to stderr (before any Python
    handler could hide it)."""

    def find_spec(self, name, path=None, target=None):
        if name != "pydrake" and not name.startswith("pydrake."):
            return None
        sys.meta_path.remove(self)  # the real finders, once
        try:
            spec = importlib.util.find_spec(name)
        finally:
            sys.meta_path.insert(0, self)
        if spec is not None and spec.loader is not None:
            spec.loader = _BlockedLoader(spec.loader)
        return spec


class _BlockedLoader:
    def __init__(self, loader):
        self.loader = loader

    # an extension module initialises in create_module, a Python one in exec_module
    def create_module(self, spec):
        with _sigint_blocked():
            return self.loader.create_module(spec)

    def exec_module(self, module):
        with _sigint_blocked():
            self.loader.exec_module(module)


def remember_sigint() -> None:
    """From now on a SIGINT raises KeyboardInterrupt as Python's own handler does, and is
    remembered (:func:`sigint_arrived`); during pydrake's import it waits until the import
    is done. An extension module whose import it still interrupts reports it as an
    ImportError, which is then known to be the Ctrl-C."""
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, _remember_sigint)
        if "pydrake" not in sys.modules:
            sys.meta_path.insert(0, _SigintAfterImport())


def sigint_arrived() -> bool:
    return bool(_SIGINTS)
