"""Calls run in a child process that is replaced every N calls: a bound on what a process
that builds one Drake diagram per call keeps.

pydrake 1.51 never frees a Diagram that holds a Python system: the builder's ref-cycle peers
go through the Python systems, which Python's gc does not collect (and emptying the peers by
hand crashes the interpreter), so each build of the DIABLO diagram stays in its process, ~4 MB
(``docs/performance.md``). :func:`call` runs ``fn(*args)`` in a child of the calling thread
(a new ``python``, replaced after ``calls_per_child`` calls), so the caller stays flat and a
child's growth is bounded by N builds. The child's first call pays the imports and the first
build (~3 s).

The child is a plain subprocess speaking pickle over its stdin and a copy of its stdout (its
own prints go to stderr), not a ``multiprocessing`` child: a dask worker is a daemonic
process, which ``multiprocessing`` refuses children.
"""

from __future__ import annotations

import atexit
import os
import pickle
import subprocess
import sys
import threading

_LOCAL = threading.local()  # .child: this thread's _Child
_CHILDREN: list = []  # every live one, closed at exit
_BOOT = ("import pickle, sys; sys.path[:0] = pickle.load(sys.stdin.buffer); "
         "from diablo_drake.analysis.recycled import serve; serve()")


class ChildDiedError(RuntimeError):
    """The child process ended in the middle of a call (killed, crashed, ``os._exit``)."""


class _Child:
    def __init__(self, calls: int):
        self.left = calls
        self.proc = subprocess.Popen([sys.executable, "-c", _BOOT], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, env={**os.environ,
                                     "DIABLO_RECYCLED_PARENT": str(os.getpid())})
        self._send(list(sys.path))
        _CHILDREN.append(self)

    def _send(self, obj) -> None:
        pickle.dump(obj, self.proc.stdin, protocol=pickle.HIGHEST_PROTOCOL)
        self.proc.stdin.flush()

    def call(self, fn, args):
        self.left -= 1
        try:
            self._send((fn, args))
            ok, value = pickle.load(self.proc.stdout)
        except (EOFError, OSError, pickle.UnpicklingError) as err:
            self.close()
            raise ChildDiedError(f"the child process of {fn.__name__} ended in the call "
                                 f"(exit code {self.proc.returncode}): {err}") from None
        if ok:
            return value
        raise value

    def close(self) -> None:
        if self in _CHILDREN:
            _CHILDREN.remove(self)
        try:
            self.proc.stdin.close()  # EOF: the child returns from serve()
            self.proc.wait(10)
        except (OSError, subprocess.TimeoutExpired):
            self.proc.kill()
            self.proc.wait()
        finally:
            self.proc.stdout.close()  # else a ResourceWarning when it is collected


def call(fn, *args, calls_per_child: int):
    """``fn(*args)`` (both picklable, ``fn`` importable by name) in this thread's child,
    replaced every ``calls_per_child`` calls. What ``fn`` raises is raised here (an exception
    that does not pickle as a ``RuntimeError`` with its ``Type: message``); a child that ends
    in a call raises :class:`ChildDiedError`, and the next call gets a new child."""
    if isinstance(calls_per_child, bool) or not isinstance(calls_per_child, int) \
            or calls_per_child < 1:
        raise ValueError(f"calls_per_child={calls_per_child!r}: must be an integer >= 1")
    child = getattr(_LOCAL, "child", None)
    if child is None or child.proc.poll() is not None:
        child = _LOCAL.child = _Child(calls_per_child)
    try:
        return child.call(fn, args)
    finally:
        if child.left <= 0 or child.proc.poll() is not None:
            child.close()
            _LOCAL.child = None


def child_pids() -> list[int]:
    """The pids of this process's live children (for tests and benchmarks)."""
    return [c.proc.pid for c in _CHILDREN if c.proc.poll() is None]


@atexit.register
def _close_all() -> None:
    while _CHILDREN:
        _CHILDREN[-1].close()


def serve() -> None:
    """The child's loop: ``(fn, args)`` in, ``(True, result)`` or ``(False, exception)``
    out, until its stdin ends. SIGTERM ends it, Ctrl-C is its parent's, and a watch thread
    ends it within 0.2 s of its parent's death however that came (Linux's parent-death
    signal would follow the *thread* that started it)."""
    import signal
    import time

    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    parent = int(os.environ["DIABLO_RECYCLED_PARENT"])

    def watch():
        while os.getppid() == parent:
            time.sleep(0.2)
        os._exit(1)

    threading.Thread(target=watch, daemon=True, name="watch-parent").start()
    out = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)  # what fn prints goes to stderr, not into the replies
    stdin = sys.stdin.buffer
    while True:
        try:
            fn, args = pickle.load(stdin)
        except EOFError:
            return
        try:
            reply = (True, fn(*args))
        except Exception as err:  # the caller's to handle, as if it had run there
            reply = (False, err)
        try:
            data = pickle.dumps(reply, protocol=pickle.HIGHEST_PROTOCOL)
            pickle.loads(data)  # it must also read back (an exception's __init__ may not)
        except Exception:  # an unpicklable result or exception
            err = reply[1] if not reply[0] else TypeError("the result does not pickle")
            data = pickle.dumps((False, RuntimeError(f"{type(err).__name__}: {err}")))
        out.write(data)
        out.flush()
