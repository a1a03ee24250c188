"""What a run did, measured on the true plant state (and the estimate against it).

:class:`TruthEvaluator` turns each logged plant state into named quantities (head pose and
rates, rod angles and leg lengths per side, wheel-axle speed, loop closure, the clearance of
the head and rollers above the terrain); :func:`compute_metrics` reduces them to the
``--json`` object; :func:`log_columns` gives the ``--log`` CSV columns.

Conventions: angles are raw (no trim removed). The rod (pendulum) angle balances near
-0.085 rad at 0.20 m: the head's CoM sits 2 cm ahead of the hips, so the rods lean back to
put the CoM over the wheels. Rod angles and leg lengths are measured in the robot's heading
frame (world rotated by the head's yaw), the hip-to-wheel-axis vector's angle from the
downward vertical about the heading frame's +y (:func:`diablo_drake.model.robot.leg_from_plant`).
"""

from __future__ import annotations

import math

import numpy as np

from diablo_drake.hardware.thermal import DEFAULT_AMBIENT_C
from diablo_drake.model import robot
from diablo_drake.model.terrain import (
    SLOPE_WIDTH_M,
    TerrainConfig,
    blocks_height,
    terrain_blocks,
)
from diablo_drake.params import GRAVITY, Motor
from diablo_drake.scenarios.config import TILT_LIMIT_RAD
from diablo_drake.scenarios.motor_load import motor_load_metrics
from diablo_drake.signals import ACTUATORS, COMMAND, ESTIMATE

FALL_ANGLE_RAD = TILT_LIMIT_RAD  # |pitch| or |rod angle| beyond this: fallen
CONTACT_CLEARANCE_M = 0.005  # head box, rollers or hip axes this close to the terrain: fallen
ESTIMATION_SKIP_S = 0.5  # estimation errors are taken after the start-up transient
SETTLE_WINDOW_S = 1.0  # the settled-pendulum window at the end of the run
#: Drake's roll-pitch-yaw rates are singular at |pitch| = 90 deg (it refuses within 0.458 deg):
#: within this margin the rates are the angular velocity's components instead (rpy_rates).
GIMBAL_MARGIN_RAD = math.radians(1.0)


def rpy_rates(rpy, w_W) -> np.ndarray:
    """[roll, pitch, yaw] rates (rad/s) of ``rpy`` (a ``RollPitchYaw``) for the angular velocity
    ``w_W`` in the world: the Euler-angle rates, except within ``GIMBAL_MARGIN_RAD`` of
    |pitch| = 90 deg, where they are singular (a head pitched onto its nose): there the
    components of ``w_W`` along the head's forward axis, the heading's lateral axis and the
    vertical (what the rates tend to as the pitch goes to 0; bounded, and only a fallen
    robot reaches that pitch)."""
    pitch, yaw = rpy.pitch_angle(), rpy.yaw_angle()
    if abs(math.cos(pitch)) > math.sin(GIMBAL_MARGIN_RAD):
        return np.asarray(rpy.CalcRpyDtFromAngularVelocityInParent(w_W))
    w = np.asarray(w_W, dtype=float)
    forward = rpy.ToRotationMatrix().matrix()[:, 0]
    lateral = np.array([-math.sin(yaw), math.cos(yaw), 0.0])
    return np.array([forward @ w, lateral @ w, w[2]])


def seated(command) -> np.ndarray:
    """Per log sample, whether the command's mode lets the rollers touch (crawl, stand-up,
    sit-down, recovery): ``command`` the command log's data (rows ``COMMAND``)."""
    from diablo_drake.control.modes import SEATED_MODES

    return np.isin(np.round(command[COMMAND["mode"]]), SEATED_MODES)


def terrain_height(terrain: TerrainConfig, geometry, x, y):
    """Height (m) of the terrain's top under world points (x, y) (arrays or floats)."""
    blocks = terrain_blocks(terrain)
    if blocks:  # drop, stairs, rough: the blocks their boxes are built from
        return blocks_height(blocks, x, y)
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    h = np.zeros(np.broadcast(x, y).shape)
    x0, top, length = terrain.start_x_m, terrain.height_m, terrain.length
    if terrain.kind == "step":
        inside = (x >= x0) & (x <= x0 + length) & (np.abs(y) <= 1.0)
        h = np.where(inside, top, h)
    elif terrain.kind == "slope":
        y_track, _, x1, x2 = terrain.slope_layout(geometry)
        on = np.abs(y - y_track) <= SLOPE_WIDTH_M / 2
        tan = math.tan(math.radians(terrain.angle_deg))
        ramp = np.clip(np.minimum((x - x0) * tan, top - (x - x2) * tan), 0.0, top)
        ramp = np.where((x >= x1) & (x <= x2), top, ramp)
        h = np.where(on, ramp, h)
    return h


class TruthEvaluator:
    """Evaluates true quantities of logged plant states on a scratch context."""

    def __init__(self, plant, scene_graph, handles: robot.DiabloHandles,
                 terrain: TerrainConfig):
        from pydrake.geometry import Box, Sphere

        self.plant, self.handles, self.terrain = plant, handles, terrain
        self.context = plant.CreateDefaultContext()
        inspector = scene_graph.model_inspector()
        # Points that must stay clear of the ground: (body, point in body, radius below it).
        self.points = []
        bodies = [handles.head, *handles.roller_links.values()]
        for body in bodies:
            for gid in plant.GetCollisionGeometriesForBody(body):
                shape = inspector.GetShape(gid)
                X_BG = inspector.GetPoseInFrame(gid)
                if isinstance(shape, Box):
                    half = np.array([shape.width(), shape.depth(), shape.height()]) / 2
                    for sx in (-1, 1):
                        for sy in (-1, 1):
                            for sz in (-1, 1):
                                p_G = half * np.array([sx, sy, sz])
                                self.points.append((body, X_BG.multiply(p_G), 0.0))
                elif isinstance(shape, Sphere):
                    self.points.append((body, X_BG.translation(), shape.radius()))
        for side in robot.SIDES:
            self.points.append((handles.head, robot.hip_position_in_head(handles, side), 0.0))
        self.roller_bodies = {b.index() for b in handles.roller_links.values()}

    def evaluate(self, state: np.ndarray) -> dict[str, np.ndarray]:
        """``state``: plant [q; v] per column (the state log). Returns arrays per sample."""
        from pydrake.math import RollPitchYaw

        plant, ctx, h = self.plant, self.context, self.handles
        n = state.shape[1]
        keys = ("roll", "pitch", "yaw", "roll_rate", "pitch_rate", "yaw_rate", "x", "y",
                "speed", "head_height", "clearance", "body_clearance", "wheel_clearance",
                "pendulum_left",
                "pendulum_right",
                "leg_length_left", "leg_length_right", "loop_closure_left",
                "loop_closure_right")
        out = {k: np.empty(n) for k in keys}
        wheels = [h.leg(s).wheel_link for s in robot.SIDES]
        geometry = h.geometry
        for k in range(n):
            plant.SetPositionsAndVelocities(ctx, state[:, k])
            X_WH = plant.EvalBodyPoseInWorld(ctx, h.head)
            rpy = RollPitchYaw(X_WH.rotation())
            w_W = plant.EvalBodySpatialVelocityInWorld(ctx, h.head).rotational()
            rates = rpy_rates(rpy, w_W)
            yaw = rpy.yaw_angle()
            out["roll"][k], out["pitch"][k], out["yaw"][k] = (
                rpy.roll_angle(), rpy.pitch_angle(), yaw)
            out["roll_rate"][k], out["pitch_rate"][k], out["yaw_rate"][k] = rates
            p_wheels = [plant.EvalBodyPoseInWorld(ctx, b).translation() for b in wheels]
            v_wheels = [plant.EvalBodySpatialVelocityInWorld(ctx, b).translational()
                        for b in wheels]
            mid, v_mid = 0.5 * (p_wheels[0] + p_wheels[1]), 0.5 * (v_wheels[0] + v_wheels[1])
            out["x"][k], out["y"][k] = mid[0], mid[1]
            out["speed"][k] = v_mid[0] * math.cos(yaw) + v_mid[1] * math.sin(yaw)
            out["head_height"][k] = X_WH.translation()[2]
            for side in robot.SIDES:
                out[f"leg_length_{side}"][k], out[f"pendulum_{side}"][k] = \
                    robot.leg_from_plant(plant, ctx, h, side)
                out[f"loop_closure_{side}"][k] = robot.loop_closure_error(plant, ctx, h, side)
            clearance = body = math.inf
            for link, p_B, radius in self.points:
                p_W = plant.EvalBodyPoseInWorld(ctx, link).multiply(p_B)
                ground = float(terrain_height(self.terrain, geometry, p_W[0], p_W[1]))
                clearance = min(clearance, p_W[2] - radius - ground)
                if link.index() not in self.roller_bodies:
                    body = min(body, p_W[2] - radius - ground)
            out["clearance"][k], out["body_clearance"][k] = clearance, body
            out["wheel_clearance"][k] = min(  # lowest tyre point over the ground under it
                p[2] - geometry.wheel_radius_m
                - float(terrain_height(self.terrain, geometry, p[0], p[1])) for p in p_wheels)
        out["pendulum"] = 0.5 * (out["pendulum_left"] + out["pendulum_right"])
        out["split"] = out["pendulum_right"] - out["pendulum_left"]
        return out


def _max_abs(a):
    return float(np.max(np.abs(a))) if len(a) else None


def _rmse(a):
    return float(np.sqrt(np.mean(np.square(a)))) if len(a) else None


def fall_check(times, truth, failure=None, seated=None):
    """(fell, time, reason). Fallen: head box, a roller or a hip axis within
    ``CONTACT_CLEARANCE_M`` of the terrain (the rollers may touch where ``seated``: the
    crawl, stand-up, sit-down and recovery modes); |pitch| or a rod's |angle| beyond
    ``FALL_ANGLE_RAD``; the simulator failed; or the run ended balancing beyond recovery:
    the rods' divergent component theta + theta' / omega (omega = sqrt(g / L), the linear
    inverted pendulum's) beyond ``FALL_ANGLE_RAD``."""
    seated = np.zeros(len(times), bool) if seated is None else np.asarray(seated, bool)
    clearance = (np.where(seated, truth["body_clearance"], truth["clearance"])
                 if seated.any() else truth["clearance"])
    tests = (
        ("the head, a roller or a hip touched the ground", clearance < CONTACT_CLEARANCE_M),
        (f"|pitch| > {FALL_ANGLE_RAD} rad", np.abs(truth["pitch"]) > FALL_ANGLE_RAD),
        (f"|pendulum| > {FALL_ANGLE_RAD} rad",
         np.maximum(np.abs(truth["pendulum_left"]), np.abs(truth["pendulum_right"]))
         > FALL_ANGLE_RAD),
    )
    first = None
    for reason, flags in tests:
        if np.any(flags):
            t = float(times[int(np.argmax(flags))])
            if first is None or t < first[1]:
                first = (True, t, reason)
    if first is not None:
        return first
    if failure is not None:
        return True, failure[0], f"the simulator failed: {failure[1]}"
    if len(times) >= 2 and not seated[-1]:
        dt = times[-1] - times[-2]
        rate = (truth["pendulum"][-1] - truth["pendulum"][-2]) / dt
        L = 0.5 * (truth["leg_length_left"][-1] + truth["leg_length_right"][-1])
        xi = truth["pendulum"][-1] + rate / math.sqrt(GRAVITY / max(L, 1e-3))
        if abs(xi) > FALL_ANGLE_RAD:
            return True, float(times[-1]), ("ended beyond recovery (divergent component "
                                            f"{xi:+.2f} rad)")
    return False, None, None


def safe_mode_metrics(times, status) -> dict:
    """``safe_mode_entered``, its time and reason from the supervisor's ``status`` log
    (rows ``supervisor.STATUS``; ``None``: no supervisor in the diagram)."""
    from diablo_drake.control.supervisor import REASONS

    out = {"safe_mode_entered": False, "safe_mode_time_s": None, "safe_mode_reason": None}
    if status is None or not status.shape[1]:
        return out
    safe = status[0] > 0.5
    if np.any(safe):
        k = int(np.argmax(safe))
        out.update(safe_mode_entered=True, safe_mode_time_s=float(status[2, k]),
                   safe_mode_reason=REASONS[int(status[1, k])])
    return out


def heading_drift(times, yaw, yaw_rate_command) -> float | None:
    """The true heading's change less the commanded one (the yaw-rate command integrated),
    per minute of the run (rad/min); None for a run shorter than 1 s."""
    times = np.asarray(times)
    if len(times) < 2 or times[-1] - times[0] < 1.0:
        return None
    turned = np.unwrap(np.asarray(yaw))
    commanded = np.concatenate([[0.0], np.cumsum(
        0.5 * (yaw_rate_command[1:] + yaw_rate_command[:-1]) * np.diff(times))])
    drift = (turned[-1] - turned[0]) - (commanded[-1] - commanded[0])
    return float(drift / ((times[-1] - times[0]) / 60.0))


def compute_metrics(name, times, truth, torque, estimate, command, *, duration_s,
                    wall_time_s, failure=None, build_time_s=None, status=None,
                    joint_rates=None, motor=None, ambient_c=DEFAULT_AMBIENT_C) -> dict:
    """The ``--json`` object. ``torque``/``estimate``/``command``: the logs' data (rows are
    ``ACTUATORS``/``ESTIMATE``/``COMMAND``), sampled at ``times`` like ``truth``;
    ``status``: the supervisor's log, if any; ``joint_rates`` (``ACTUATORS`` rows), the
    ``motor`` (``params.Motor``, default Table II's) and ``ambient_c``: the motors' heat and
    energy (:mod:`diablo_drake.scenarios.motor_load`; no rates: no energy)."""
    times = np.asarray(times)
    fell, fell_time, reason = fall_check(times, truth, failure, seated(command))
    simulated = float(times[-1]) if len(times) else 0.0
    if failure is not None:
        simulated = float(failure[0])
    late = times >= min(ESTIMATION_SKIP_S, 0.5 * simulated)
    settle = times >= simulated - SETTLE_WINDOW_S
    pend = truth["pendulum"]
    wheels = [ACTUATORS[n] for n in ("left_wheel", "right_wheel")]
    joints = [ACTUATORS[n] for n in ("left_hip", "right_hip", "left_knee", "right_knee")]
    both_pend = np.concatenate([truth["pendulum_left"], truth["pendulum_right"]])
    est_pitch_err = estimate[ESTIMATE["pitch"]] - truth["pitch"]
    est_pend_err = estimate[ESTIMATE["pendulum"]] - pend
    est_pend_side = np.concatenate([
        estimate[ESTIMATE[f"pendulum_{s}"]] - truth[f"pendulum_{s}"] for s in robot.SIDES])
    loop = np.concatenate([truth["loop_closure_left"], truth["loop_closure_right"]])
    settled = pend[settle]
    return {
        "scenario": name,
        "fell": bool(fell),
        "fell_time_s": fell_time,
        "fell_reason": reason,
        "simulator_error": None if failure is None else failure[1],
        "duration_s": float(duration_s),
        "simulated_s": simulated,
        "wall_time_s": float(wall_time_s),
        "build_time_s": None if build_time_s is None else float(build_time_s),
        "realtime_factor": simulated / wall_time_s if wall_time_s > 0 else None,
        "samples": int(len(times)),
        "max_abs_pitch_rad": _max_abs(truth["pitch"]),
        "max_abs_pitch_error_rad": _max_abs(truth["pitch"] - command[COMMAND["pitch"]]),
        "max_abs_pendulum_rad": _max_abs(both_pend),
        "final_pendulum_rad": float(pend[-1]),
        "settled_pendulum_deviation_rad": _max_abs(settled - np.mean(settled)),
        "settled_pendulum_mean_rad": float(np.mean(settled)),
        "max_abs_roll_rad": _max_abs(truth["roll"]),
        "roll_variation_rad": float(np.ptp(truth["roll"])),
        "speed_rmse_mps": _rmse(truth["speed"] - command[COMMAND["speed"]]),
        "max_speed_mps": _max_abs(truth["speed"]),
        "max_abs_split_rad": _max_abs(truth["split"]),
        "yaw_rate_rmse_radps": _rmse(truth["yaw_rate"] - command[COMMAND["yaw_rate"]]),
        "heading_drift_radpm": heading_drift(times, truth["yaw"], command[COMMAND["yaw_rate"]]),
        "max_abs_wheel_torque_nm": _max_abs(torque[wheels]),
        "max_abs_joint_torque_nm": _max_abs(torque[joints]),
        "estimation_window_start_s": float(times[late][0]) if np.any(late) else None,
        "max_estimation_error_pitch_rad": _max_abs(est_pitch_err[late]),
        "rms_estimation_error_pitch_rad": _rmse(est_pitch_err[late]),
        "max_estimation_error_pendulum_rad": _max_abs(est_pend_err[late]),
        "max_estimation_error_pendulum_leg_rad": _max_abs(
            est_pend_side[np.concatenate([late, late])]),
        "max_estimation_error_roll_rad": _max_abs(
            (estimate[ESTIMATE["roll"]] - truth["roll"])[late]),
        "max_estimation_error_pitch_all_rad": _max_abs(est_pitch_err),
        "max_loop_closure_error_m": _max_abs(loop),
        "min_clearance_m": float(np.min(truth["clearance"])),
        "max_wheel_clearance_m": float(np.max(truth["wheel_clearance"])),
        "min_body_clearance_m": float(np.min(truth["body_clearance"])),
        "torques_finite": bool(np.all(np.isfinite(torque))),
        **safe_mode_metrics(times, status),
        **motor_load_metrics(times, torque, joint_rates, truth["speed"], motor or Motor(),
                             ambient_c, status),
    }


def log_columns(times, truth, torque, estimate, command) -> dict[str, np.ndarray]:
    """The ``--log`` CSV columns (truth, commands, torques in N m; ``est_``: the estimate)."""
    c, e = COMMAND.i, ESTIMATE.i
    cols = {
        "t": times,
        "speed_mps": truth["speed"], "speed_cmd_mps": command[c["speed"]],
        "pitch_rad": truth["pitch"], "pitch_cmd_rad": command[c["pitch"]],
        "roll_rad": truth["roll"], "roll_cmd_rad": command[c["roll"]],
        "yaw_rad": truth["yaw"],
        "yaw_rate_radps": truth["yaw_rate"], "yaw_rate_cmd_radps": command[c["yaw_rate"]],
        "pendulum_left_rad": truth["pendulum_left"],
        "pendulum_right_rad": truth["pendulum_right"],
        "leg_length_left_m": truth["leg_length_left"],
        "leg_length_right_m": truth["leg_length_right"],
        "leg_length_cmd_m": command[c["leg_length"]],
        "split_rad": truth["split"], "split_cmd_rad": command[c["split"]],
        "head_height_m": truth["head_height"],
        "x_m": truth["x"], "y_m": truth["y"],
        "clearance_m": truth["clearance"],
        "wheel_clearance_m": truth["wheel_clearance"],
        "body_clearance_m": truth["body_clearance"],
        "loop_closure_left_m": truth["loop_closure_left"],
        "loop_closure_right_m": truth["loop_closure_right"],
    }
    for k, name in enumerate(ACTUATORS.names):
        cols[f"tau_{name}"] = torque[k]
    for name, key in (("pitch_rad", "pitch"), ("pendulum_left_rad", "pendulum_left"),
                      ("pendulum_right_rad", "pendulum_right"), ("roll_rad", "roll"),
                      ("speed_mps", "speed"), ("yaw_rate_radps", "yaw_rate"),
                      ("split_rad", "split"), ("leg_length_left_m", "leg_length_left"),
                      ("leg_length_right_m", "leg_length_right"), ("x_m", "x")):
        cols[f"est_{name}"] = estimate[e[key]]
    return cols
