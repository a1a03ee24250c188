"""A second engine: the same robot and the same control laws on MuJoCo, as a cross-check.

Behind the optional extra ``[mujoco]`` (``pip install 'diablo-drake[mujoco]'``).

* :func:`mjcf` (:mod:`.model`): the MJCF of ``models/diablo.urdf``'s robot, the same
  masses, inertias, joint limits and wheel radius, its parallelogram loops closed by
  ``connect`` equality constraints, on the scenario's terrain.
* :class:`MujocoLoop` / :func:`simulate` (:mod:`.loop`): the whole controller at 1 kHz on
  MuJoCo's IMU and joint sensors, with the same noise models, through the objects the Drake
  diagram wraps (:mod:`.stack`: the estimator, the controllers' laws, the mixer, the mode
  manager, the command shaper, the mode torque and the supervisor; the sensor faults and
  delay, the motor envelope and the weak-motor faults).
* :func:`crosscheck` (:mod:`.crosscheck`): a scenario on both engines, its metrics side by
  side with their differences and tolerances (``diablo-drake crosscheck``; the scenarios
  and the known differences in :mod:`.cases`).

docs/crosscheck.md has the measurements and what differs between the engines, and why.
"""

from __future__ import annotations

INSTALL_HINT = "pip install 'diablo-drake[mujoco]'"


def require_mujoco():
    """Import ``mujoco``, or raise ImportError with the one line that installs it. MuJoCo's
    warnings then go to the ``diablo_drake.mujoco`` logger (:func:`_log_warning`)."""
    try:
        import mujoco
    except ImportError as err:
        raise ImportError(f"diablo_drake.mujoco needs the mujoco package ({err}): "
                          f"{INSTALL_HINT}") from None
    if mujoco.get_mju_user_warning() is None:  # a handler the user installed stays
        mujoco.set_mju_user_warning(_log_warning)
    return mujoco


def _log_warning(message: str) -> None:
    """MuJoCo's warning handler: the message to the ``diablo_drake.mujoco`` logger (stderr
    by default). MuJoCo's own handler prints it to stdout and appends it to
    ``MUJOCO_LOG.TXT`` in the working directory. A diverged state is still counted in
    ``MjData.warning``, which :class:`MujocoLoop` reads."""
    import logging

    logging.getLogger("diablo_drake.mujoco").warning("MuJoCo: %s", message)


require_mujoco()

from diablo_drake.mujoco.crosscheck import (  # noqa: E402
    SCENARIOS,
    TOLERANCES,
    crosscheck,
    format_report,
)
from diablo_drake.mujoco.loop import MujocoLoop, MujocoResult, simulate  # noqa: E402
from diablo_drake.mujoco.model import MujocoContact, StateMap, mjcf  # noqa: E402

__all__ = ["INSTALL_HINT", "SCENARIOS", "TOLERANCES", "MujocoContact", "MujocoLoop",
           "MujocoResult", "StateMap", "crosscheck", "format_report", "mjcf", "require_mujoco",
           "simulate"]
