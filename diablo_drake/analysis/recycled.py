"""Calls run in a child process that is replaced every N calls: a bound on what a process
that builds one Drake diagram per call keeps.

pydrake 1.51 never frees a Diagram that holds a Python system: the builder's ref-cycle peers
go through the Python systems, which Python's gc does not collect (and emptying the peers by
hand crashes the interpreter), so each build of the DIABLO diagram stays in its process, ~4 MB
(``docs/performance.md``). :func:`call` runs ``fn(*args)`` in this process's child (spawned,
one per ``calls_per_child``), so the process that calls it stays flat and the child's growth
is bounded by N builds. The child's first call pays the imports and the first build (~3 s).
"""

from __future__ import annotations

import os

_POOLS: dict = {}  # calls_per_child -> this process's ProcessPoolExecutor


def _pool(calls_per_child: int):
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    if calls_per_child not in _POOLS:
        _POOLS[calls_per_child] = ProcessPoolExecutor(
            1, mp_context=multiprocessing.get_context("spawn"), initializer=_child_init,
            initargs=(os.getpid(),), max_tasks_per_child=calls_per_child)
    return _POOLS[calls_per_child]


def _child_init(parent_pid: int) -> None:
    """In the child: SIGTERM ends it, Ctrl-C is its parent's to handle, and it ends within
    0.2 s of its parent's death, however the parent died. (A watch thread, not Linux's
    parent-death signal, which follows the *thread* that forked: a pool's threads come and
    go.)"""
    import signal
    import threading
    import time

    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGINT, signal.SIG_IGN)

    def watch():
        while os.getppid() == parent_pid:
            time.sleep(0.2)
        os._exit(1)

    threading.Thread(target=watch, daemon=True, name="watch-parent").start()


def call(fn, *args, calls_per_child: int):
    """``fn(*args)`` (both picklable, ``fn`` importable by name) in this process's child,
    replaced every ``calls_per_child`` calls. What ``fn`` raises is raised here; a child that
    dies in a call raises ``BrokenProcessPool``, and the next call gets a new child."""
    from concurrent.futures.process import BrokenProcessPool

    if not (isinstance(calls_per_child, int) and calls_per_child >= 1):
        raise ValueError(f"calls_per_child={calls_per_child!r}: must be an integer >= 1")
    try:
        return _pool(calls_per_child).submit(fn, *args).result()
    except BrokenProcessPool:
        _POOLS.pop(calls_per_child).shutdown(wait=False)
        raise


def child_pids() -> list[int]:
    """The pids of this process's live children of :func:`call` (for tests and benchmarks)."""
    return [p.pid for pool in _POOLS.values()
            for p in (getattr(pool, "_processes", None) or {}).values() if p.is_alive()]
