"""No leak per build where it is ours to stop. pydrake 1.51 keeps every Diagram that holds a
Python system alive for the life of the process (its ref-cycle peers run through Python
systems that Python's gc does not collect): the first test records that, and turns into a
failure the day pydrake frees them (then the workarounds below can go). The workarounds: the
gym env reuses its diagram across resets of one model, with the same observations as a
rebuilt one; a campaign's runs go to a child process replaced every N runs, whose growth is
bounded by N builds.

The bounds are in live ``Diagram`` objects (the count ``gc`` sees) and in RSS: 50 builds that
kept 1 MB each would break either."""

import gc
import os
import time
import warnings

import numpy as np
import pytest
from pydrake.systems.framework import Diagram

import diablo_drake as dd
from diablo_drake.analysis import recycled

BUILDS = 50
RSS_BOUND_MB = 25.0  # half of what 50 builds of a 1 MB leak would add


def _rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 1e6


def _diagrams() -> int:
    gc.collect()
    return sum(isinstance(o, Diagram) for o in gc.get_objects())


def _build_run_release(config) -> None:
    sim = dd.DiabloSimulation(config)
    sim.run(0.01)


@pytest.mark.xfail(strict=True, reason="pydrake 1.51 never frees a Diagram holding a Python "
                   "system (ref-cycle peers through uncollected Python systems)")
def test_builds_and_releases_keep_nothing_in_process():
    config = dd.load_config("balance", warn=False)
    _build_run_release(config)  # the first build designs the gain schedules (lru caches)
    diagrams, rss = _diagrams(), _rss_mb()
    for _ in range(BUILDS):
        _build_run_release(config)
    grown_by = _diagrams() - diagrams
    assert grown_by < BUILDS, f"{grown_by} Diagrams kept by {BUILDS} builds"
    assert _rss_mb() - rss < RSS_BOUND_MB


# -- the gym env ---------------------------------------------------------------------------
def _env(**kwargs):
    dgym = pytest.importorskip("diablo_drake.gym")  # gymnasium is an extra
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return dgym.DiabloEnv(episode_s=0.5, **kwargs)


def _episode(env, seed: int, steps: int = 30) -> np.ndarray:
    """The observations of ``steps`` steps from reset(seed), driving forward."""
    obs = [env.reset(seed=seed)[0]]
    action = env.neutral_action() + [0.3, 0.2, 0.0, 0.0]
    for _ in range(steps):
        obs.append(env.step(action)[0])
    return np.array(obs)


def test_gym_resets_of_one_model_reuse_the_diagram_and_stay_flat():
    env = _env(variations=False)
    env.reset(seed=0)
    first = env.simulator
    diagrams, rss = _diagrams(), _rss_mb()
    for seed in range(BUILDS):
        env.reset(seed=seed)
    assert env.simulator is first
    assert _diagrams() == diagrams
    assert _rss_mb() - rss < RSS_BOUND_MB


def test_a_reused_diagram_gives_a_rebuilt_ones_observations():
    """Seed 3 after other episodes in a reused diagram, against seed 3 in a fresh env (the
    diagram built for it): the same observations, bit for bit; another seed differs."""
    reused = _env(variations=False)
    _episode(reused, 5)  # a driven episode first: the context is far from its defaults
    again = _episode(reused, 3)
    fresh = _episode(_env(variations=False), 3)
    np.testing.assert_array_equal(again, fresh)
    assert reused.seed_value == 3 and reused.config.seed == 3
    assert not np.array_equal(_episode(reused, 4), fresh)
    np.testing.assert_array_equal(_episode(reused, 3), fresh)


def test_a_varied_robot_is_another_model_and_rebuilds():
    env = _env(variations=True)
    env.reset(seed=1)
    first = env.simulator
    env.reset(seed=2)
    assert env.simulator is not first
    np.testing.assert_array_equal(_episode(env, 1), _episode(_env(variations=True), 1))


# -- a campaign's worker ---------------------------------------------------------------------
def _build_in_child(seed: int) -> tuple[int, int]:
    """In the recycled child: a build, a short run; (pid, live Diagrams)."""
    _build_run_release(dd.load_config("balance", warn=False).replace({"seed": seed}))
    return os.getpid(), _diagrams()


def test_recycled_children_are_replaced_every_n_calls_and_the_caller_builds_nothing():
    n = 3
    before = _diagrams()
    results = [recycled.call(_build_in_child, seed, calls_per_child=n) for seed in range(7)]
    pids = [pid for pid, _ in results]
    assert os.getpid() not in pids
    assert [len(set(pids[i:i + n])) for i in range(0, 7, n)] == [1, 1, 1]
    assert len(set(pids)) == 3  # a new child after each n calls
    # in each child the kept Diagrams grow per build (pydrake's), and stop at n builds
    per_build = results[1][1] - results[0][1]
    assert per_build > 0
    assert max(count for _, count in results) <= results[0][1] + (n - 1) * per_build
    assert _diagrams() == before


def test_what_the_child_raises_is_raised_and_a_dead_child_is_replaced():
    with pytest.raises(ZeroDivisionError):
        recycled.call(divmod, 1, 0, calls_per_child=2)
    with pytest.raises(recycled.ChildDiedError):
        recycled.call(os._exit, 3, calls_per_child=2)
    assert not recycled.child_pids()
    assert recycled.call(divmod, 7, 2, calls_per_child=2) == (3, 1)
    with pytest.raises(ValueError, match="calls_per_child"):
        recycled.call(divmod, 7, 2, calls_per_child=0)


class _NeedsTwoArgsError(Exception):
    def __init__(self, a, b):
        super().__init__(f"{a} and {b}")


def _raise_unpicklable():
    raise _NeedsTwoArgsError(1, 2)  # pickles, but does not read back: args is one string


def test_an_exception_that_does_not_read_back_is_a_runtime_error_naming_it():
    with pytest.raises(RuntimeError, match="_NeedsTwoArgsError: 1 and 2"):
        recycled.call(_raise_unpicklable, calls_per_child=2)
    assert recycled.call(divmod, 9, 4, calls_per_child=2) == (2, 1)  # the protocol holds


def test_the_child_ends_with_its_parent_killed():
    import signal
    import subprocess
    import sys

    psutil = pytest.importorskip("psutil")
    parent = subprocess.Popen([sys.executable, "-c", "import time; from diablo_drake.analysis"
                               " import recycled; recycled.call(time.sleep, 120, "
                               "calls_per_child=1)"])
    try:
        children = []
        for _ in range(300):
            children = psutil.Process(parent.pid).children()
            if children:
                break
            time.sleep(0.05)
        assert children, "no child started"
        parent.send_signal(signal.SIGKILL)
        parent.wait(10)
        _, alive = psutil.wait_procs(children, timeout=5)
        assert not alive, f"orphaned: {alive}"
    finally:
        parent.kill()


def test_a_recycled_child_leaves_no_pipe_open():
    """A child closed after its last call closes both its pipes (an open one was a
    ResourceWarning at the interpreter's exit)."""
    import gc
    import math
    import warnings

    from diablo_drake.analysis import recycled

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert recycled.call(math.sqrt, 4.0, calls_per_child=1) == 2.0
        gc.collect()
    assert not [w for w in caught if issubclass(w.category, ResourceWarning)], caught
