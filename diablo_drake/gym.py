"""``DiabloEnv``: DIABLO's model-based stack as a Gymnasium environment (``pydrake.gym``).

    import gymnasium
    import diablo_drake.gym  # registers diablo_drake/DiabloBalance-v0

    env = gymnasium.make("diablo_drake/DiabloBalance-v0")
    obs, info = env.reset(seed=3)       # Monte Carlo run 3's robot, sensors and push
    obs, reward, terminated, truncated, info = env.step([0.5, 0.0, 0.20, 0.0])

(``gymnasium.make("diablo_drake.gym:diablo_drake/DiabloBalance-v0")`` imports the module
itself.) gymnasium is an optional extra: ``pip install 'diablo-drake[gym]'``.

The environment is Drake's own :class:`pydrake.gym.DrakeGymEnv` on the whole diagram of
:func:`~diablo_drake.diagram.build_diablo_diagram` with its ``command`` input exported. The
policy sits *above* the model-based stack (estimator, balance LQR, height, roll, yaw, split,
modes, supervisor), as teleop or a planner would:

* **action** (``Box``, 4): the command, ``[speed m/s, yaw rate rad/s, leg length m, head
  pitch rad]``, within the robot's limits: speed +-2.15 m/s (the wheels' no-load speed),
  yaw rate +-8.9 rad/s (the no-load speed at the half track), leg length [0.06, 0.2681] m,
  head pitch +-0.5 rad. :class:`ActionToCommand` clamps it to those bounds and writes the
  ``COMMAND`` layout (roll and split 0, no mode request). A step in the action is a step in
  the reference (the YAML commands' smoothing is the scenario source's, not the port's).
* **observation** (``Box``, 22, unbounded): the estimator's output (``ESTIMATE`` layout:
  pitch, pendulum, x, their rates, speed, per-leg angles and lengths, roll, yaw, split...),
  what the controllers themselves see; no true state.
* **reward** per step, in [0, 1], from the true plant state at the step's end::

      r = 1 - 0.5 min(1, (e_v / 0.5 m/s)^2) - 0.25 min(1, (e_yaw / 1 rad/s)^2)
            - 0.25 min(1, (e_pitch / 0.3 rad)^2)

  ``e_v``: the wheel axles' speed along the heading minus the commanded speed (or
  ``target_speed_mps`` when given: a task speed the policy should reach), ``e_yaw``: the
  head's yaw rate minus the commanded one, ``e_pitch``: the head pitch minus the commanded
  one. A standing, tracking robot earns ~1 per step, so the return also counts the time
  it stayed up; the step on which it falls earns 0.
* **termination**: a fall, as :func:`diablo_drake.scenarios.metrics.fall_check` defines it
  (|head pitch| or a rod's |angle| beyond 1.2 rad, or the head, a roller or a hip axis
  within 5 mm of the ground), checked at the end of every step by a Drake monitor
  (``Simulator.set_monitor``: ``EventStatus.ReachedTermination``), DrakeGymEnv's own
  termination mechanism. **truncation**: at ``episode_s`` (default 10 s), or when the
  simulator throws (DrakeGymEnv's convention).
* **reset(seed=S)** draws Monte Carlo run S (:func:`diablo_drake.analysis.montecarlo.draw`
  over ``episode_s``: head mass and CoM, tyre friction, IMU noise and biases, sensor delay,
  motor torque scales, one push in the middle half of the episode) and seeds the sensor
  noise with S; ``reset()`` without a seed takes the next seed from ``env.np_random``.
  ``variations=False`` keeps the nominal robot (only the noise seed changes): its resets
  reuse one diagram (a fresh default context, reseeded), since pydrake keeps every
  built diagram with Python systems alive (``docs/performance.md``). The robot
  variations change the model (masses, friction, delay buffers), so such a reset rebuilds
  the diagram: that costs ~15 ms (after the first build, ~0.5 s, which designs the gain
  schedules), against ~7 s of wall time for a 10 s episode, and ~4 MB that pydrake never
  frees.

Each step advances ``time_step`` (default 0.01 s: ten controller periods of 1 ms). The
episode's Monte Carlo draw is ``env.unwrapped.draw``, its config ``env.unwrapped.config``.
"""

# Size: about 480 lines, above the package's ~450: the environment's observation, reward,
# termination, reuse across resets and rendering are one Gymnasium contract on one diagram,
# read together; the action-to-command system and the truth reader are the two small
# systems it alone builds.

from __future__ import annotations

import dataclasses as dc
import math

try:
    import gymnasium
    from pydrake.gym import DrakeGymEnv
except ImportError as err:  # gymnasium is the optional `gym` extra
    raise ImportError(f"diablo_drake.gym needs gymnasium ({err}): "
                      "pip install 'diablo-drake[gym]'") from err

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, EventStatus, LeafSystem

from diablo_drake.signals import COMMAND, ESTIMATE, SIDES

ENV_ID = "diablo_drake/DiabloBalance-v0"
MAX_PITCH_COMMAND_RAD = 0.5
ACTION_NAMES = ("speed_mps", "yaw_rate_radps", "leg_length_m", "pitch_rad")
# The reward's scales (see the module docstring) and weights.
SPEED_SCALE_MPS, YAW_RATE_SCALE_RADPS, PITCH_SCALE_RAD = 0.5, 1.0, 0.3
SPEED_WEIGHT, YAW_RATE_WEIGHT, PITCH_WEIGHT = 0.5, 0.25, 0.25


def action_bounds(config) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) of the action: what the robot of ``config`` can be commanded."""
    from diablo_drake.config import _limits

    leg_min, leg_max, v_max, half_track = _limits(config)
    high = np.array([v_max, v_max / half_track, leg_max, MAX_PITCH_COMMAND_RAD])
    low = np.array([-v_max, -v_max / half_track, leg_min, -MAX_PITCH_COMMAND_RAD])
    return low, high


class ActionToCommand(LeafSystem):
    """The policy's action clamped to the robot's limits, as a ``COMMAND`` vector.

    .. pydrake_system::

        name: ActionToCommand
        input_ports:
        - action
        output_ports:
        - command

    ``action``: [speed m/s, yaw rate rad/s, leg length m, head pitch rad]. The other fields
    are those of :func:`~diablo_drake.diagram.command_vector` with none given: roll and
    split 0, every rate and acceleration 0, no mode request.
    """

    def __init__(self, low, high):
        from diablo_drake.diagram import command_vector

        super().__init__()
        self._low, self._high = np.array(low, float), np.array(high, float)
        self._template = command_vector()
        self._index = [COMMAND[k] for k in ("speed", "yaw_rate", "leg_length", "pitch")]
        self.action_port = self.DeclareVectorInputPort("action", len(ACTION_NAMES))
        self.DeclareVectorOutputPort(
            "command", COMMAND.size, self._calc,
            prerequisites_of_calc={self.action_port.ticket()})

    def _calc(self, context, output):
        out = self._template.copy()
        out[self._index] = np.clip(self.action_port.Eval(context), self._low, self._high)
        output.SetFromVector(out)


class _Truth:
    """What the reward and the fall monitor read from the true plant state."""

    def __init__(self, built, step_s: float):
        from diablo_drake.scenarios import metrics as mx

        self.plant, self.handles, self.terrain = built.plant, built.robot, built.config.terrain
        points = mx.TruthEvaluator(built.plant, built.scene_graph, built.robot,
                                   self.terrain).points
        by_body: dict = {}
        for body, p_B, radius in points:
            by_body.setdefault(body.index(), (body, []))[1].append((p_B, radius))
        self.clear_points = [(body, np.array([p for p, _ in pts]).T,
                              np.array([r for _, r in pts])) for body, pts in by_body.values()]
        self.flat = self.terrain.kind == "flat"
        self.wheels = [built.robot.leg(s).wheel_link for s in SIDES]
        self._step_s = step_s
        self._fall_at = None  # (env step index, fall())

    def angles(self, plant_context) -> tuple[float, float, float]:
        """(head pitch, left rod angle, right rod angle), rad."""
        from pydrake.math import RollPitchYaw

        from diablo_drake.model import robot

        R_WH = self.plant.EvalBodyPoseInWorld(plant_context, self.handles.head).rotation()
        pitch = RollPitchYaw(R_WH).pitch_angle()
        rods = [robot.leg_from_plant(self.plant, plant_context, self.handles, s)[1]
                for s in SIDES]
        return pitch, rods[0], rods[1]

    def clearance(self, plant_context) -> float:
        """The head box's corners', the rollers' and the hip axes' lowest height over the
        terrain (m)."""
        from diablo_drake.scenarios import metrics as mx

        lowest = math.inf
        for body, p_B, radius in self.clear_points:
            p_W = self.plant.EvalBodyPoseInWorld(plant_context, body).multiply(p_B)
            z = p_W[2] - radius
            if not self.flat:
                z = z - mx.terrain_height(self.terrain, self.handles.geometry, p_W[0], p_W[1])
            lowest = min(lowest, float(np.min(z)))
        return lowest

    def fall(self, plant_context) -> str | None:
        """Why the robot has fallen (``fall_check``'s reasons), or None. Once per env step:
        the monitor, the reward and the info of a step ask at its end. (DrakeGymEnv advances
        to ``t + time_step``, which drifts off the controller's grid by an ulp: the
        simulator stops at the grid time and then takes a sliver step, and the monitor runs
        at both.)"""
        step = round(plant_context.get_time() / self._step_s)
        if self._fall_at is None or self._fall_at[0] != step:
            self._fall_at = (step, self._fall(plant_context))
        return self._fall_at[1]

    def _fall(self, plant_context) -> str | None:
        from diablo_drake.scenarios.metrics import CONTACT_CLEARANCE_M, FALL_ANGLE_RAD

        pitch, left, right = self.angles(plant_context)
        if abs(pitch) > FALL_ANGLE_RAD:
            return f"|pitch| > {FALL_ANGLE_RAD} rad"
        if max(abs(left), abs(right)) > FALL_ANGLE_RAD:
            return f"|pendulum| > {FALL_ANGLE_RAD} rad"
        if self.clearance(plant_context) < CONTACT_CLEARANCE_M:
            return "the head, a roller or a hip touched the ground"
        return None

    def speed_and_yaw_rate(self, plant_context) -> tuple[float, float]:
        """The wheel axles' speed along the heading (m/s) and the head's yaw rate (rad/s)."""
        from pydrake.math import RollPitchYaw

        from diablo_drake.scenarios.metrics import rpy_rates

        plant, head = self.plant, self.handles.head
        rpy = RollPitchYaw(plant.EvalBodyPoseInWorld(plant_context, head).rotation())
        w_W = plant.EvalBodySpatialVelocityInWorld(plant_context, head).rotational()
        yaw_rate = rpy_rates(rpy, w_W)[2]
        v = sum(plant.EvalBodySpatialVelocityInWorld(plant_context, b).translational()
                for b in self.wheels) / len(self.wheels)
        yaw = rpy.yaw_angle()
        return float(v[0] * math.cos(yaw) + v[1] * math.sin(yaw)), float(yaw_rate)


def _model_key(config) -> dict:
    """What a built diagram depends on: the config as data, the seed aside (Drake's own
    structs in the tree, such as the plant config, compare by identity, data by value)."""
    from diablo_drake.config import to_dict

    return to_dict(dc.replace(config, seed=0))


#: The longest env step: the balance's slow modes are at 2-4 rad/s, so a policy acting less
#: often than this only watches the robot fall.
MAX_ENV_STEP_S = 1.0


class DiabloEnv(DrakeGymEnv):
    """DIABLO balancing under its model-based stack, as a Gymnasium environment (see the
    module docstring for the spaces, the reward, termination and reset).

    Parameters
    ----------
    scenario:
        The base config (a built-in name, a YAML path, a dict or a ``DiabloConfig``;
        default ``balance``: standing at 0.20 m from a 0.1 rad lean). Its command profile is
        unused: the action is the command.
    time_step:
        Seconds per ``step`` (a whole number of controller periods, 1 ms each).
    episode_s:
        The episode's length: truncation, and the span the push time is drawn over.
    variations:
        Draw the Monte Carlo variations at each reset (else the nominal robot, no push).
    target_speed_mps:
        Reward the speed against this task speed instead of the commanded one.
    render_mode:
        None, or ``"human"``: a Meshcat view: ``meshcat``, or without one a Meshcat started
        at the first :meth:`step` (gymnasium's human mode draws as the episode steps; the
        episode's simulator is then built again with the view, from the same reset state).
        Constructing, resetting and rendering before a step start no server: neither does
        gymnasium's ``check_env``, which makes and renders each declared mode. Only the
        human mode has a Meshcat.
    """

    metadata = {"render_modes": ["human"], "render_fps": 60}

    def __init__(self, scenario="balance", *, time_step: float = 0.01,
                 episode_s: float = 10.0, variations: bool = True,
                 target_speed_mps: float | None = None, render_mode: str | None = None,
                 meshcat=None):
        from diablo_drake.config import DiabloConfig, check_duration, load_config

        base = scenario if isinstance(scenario, DiabloConfig) else load_config(scenario)
        dt = base.dt_s
        periods = float(time_step) / dt
        if not (math.isfinite(periods) and periods >= 1 - 1e-9
                and abs(periods - round(periods)) < 1e-6):
            raise ValueError(f"DiabloEnv: time_step={time_step!r}: must be a whole number of "
                             f"controller periods ({dt:g} s)")
        if float(time_step) > MAX_ENV_STEP_S:
            raise ValueError(f"DiabloEnv: time_step={time_step!r}: allowed up to "
                             f"{MAX_ENV_STEP_S:g} s (a policy that acts less often does not "
                             "balance the robot)")
        if render_mode not in (None, "human"):
            raise ValueError(f"DiabloEnv: render_mode={render_mode!r}: allowed None, 'human'")
        if target_speed_mps is not None and not math.isfinite(float(target_speed_mps)):
            raise ValueError(f"DiabloEnv: target_speed_mps={target_speed_mps!r}: must be "
                             "finite")
        self.base_config = base
        self.episode_s = check_duration(episode_s, "DiabloEnv", "episode_s")
        self.variations = bool(variations)
        self.target_speed_mps = None if target_speed_mps is None else float(target_speed_mps)
        self.controller_periods_per_step = int(round(periods))
        self.meshcat = meshcat if render_mode == "human" else None
        low, high = action_bounds(base)
        self._low, self._high = low, high
        self.seed_value = self.draw = self.config = self.built = self._truth = None
        self._next_seed = self._reseed = self._built_for = None
        # DrakeGymEnv writes its render modes into self.metadata: give it the instance's own
        # dict (not the class's), and set the modes of this environment after it.
        self.metadata = dict(self.metadata)
        super().__init__(
            simulator=self._make_simulator,
            time_step=self.controller_periods_per_step * dt,
            action_space=gymnasium.spaces.Box(low, high, dtype=np.float64),
            observation_space=gymnasium.spaces.Box(-np.inf, np.inf, (ESTIMATE.size,),
                                                   dtype=np.float64),
            reward=self._reward, action_port_id="action", observation_port_id="estimate",
            render_mode="human", reset_handler=self._reset_handler)
        # DrakeGymEnv's render_mode defaults to "human"; this one renders only to Meshcat.
        self.metadata = {"render_modes": ["human"], "render_fps": 60}
        self.render_mode = render_mode
        # DrakeGymEnv drops any info_handler (`info_handler is callable(...)`): set it here.
        self.info_handler = self._info

    # -- the episode's simulator ---------------------------------------------------------
    def episode_config(self, seed: int):
        """The config of the episode of ``seed``: the base with the Monte Carlo draw of run
        ``seed`` over ``episode_s`` (or only the seed, with ``variations=False``)."""
        from diablo_drake.analysis import montecarlo
        from diablo_drake.config import load_config

        if self.variations:
            draw = montecarlo.draw(seed, self.episode_s)
            overrides = montecarlo.config_overrides(draw, self.base_config)
        else:
            draw, overrides = None, {"seed": int(seed)}
        overrides["duration_s"] = self.episode_s
        return draw, load_config(self.base_config, overrides)

    def neutral_action(self) -> np.ndarray:
        """Standing still at the initial pose's leg length and head pitch."""
        ini = self.base_config.initial
        return np.clip([0.0, 0.0, ini.leg_length_m, ini.pitch_rad], self._low, self._high)

    def _make_simulator(self, generator) -> Simulator:
        from diablo_drake.diagram import build_diablo_diagram

        seed = self._next_seed
        if seed is None:  # called outside reset(): a seed from Drake's generator
            seed = int(generator()) % 2**32
        self._next_seed = None
        self.seed_value = seed
        self.draw, config = self.episode_config(seed)
        if self._reusable(config):
            self.config, self._reseed = config, seed
            return self._reused_simulator()
        self.config, self._reseed = config, None
        built = build_diablo_diagram(self.config, export_command=True, meshcat=self.meshcat)
        builder = DiagramBuilder()
        diablo = builder.AddSystem(built.diagram)
        action = builder.AddNamedSystem("action", ActionToCommand(self._low, self._high))
        builder.ExportInput(action.get_input_port(), "action")
        builder.Connect(action.get_output_port(), diablo.GetInputPort("command"))
        for name in ("estimate", "plant_state", "command", "status", "mode"):
            builder.ExportOutput(diablo.GetOutputPort(name), name)
        diagram = builder.Build()
        diagram.set_name("diablo_env")
        self.built, self._truth = built, _Truth(built, self.time_step)
        simulator = Simulator(diagram)
        # The systems initialise from their inputs: the action port has a value from the
        # start (DrakeGymEnv's reset calls Initialize before the reset handler).
        diagram.GetInputPort("action").FixValue(simulator.get_mutable_context(),
                                                self.neutral_action())
        simulator.set_monitor(self._monitor)
        self._built_for = (_model_key(config), self.meshcat)
        return simulator

    # pydrake 1.51 never frees a Diagram that holds a Python system (the builder's ref-cycle
    # peers go through the Python systems, which Python's gc does not collect; breaking the
    # peers by hand crashes): each build costs ~4 MB for the life of the process. So an
    # episode whose model is the one built (only the seed differs: ``variations=False``)
    # reuses the diagram and its simulator, reset to a fresh default context and reseeded
    # as a rebuilt one would be. A varied robot is another model (its URDF, its friction,
    # its delay line's taps): that reset builds again.
    def _reusable(self, config) -> bool:
        return (self.simulator is not None and self._built_for is not None
                and self._built_for == (_model_key(config), self.meshcat))

    def _reused_simulator(self) -> Simulator:
        simulator = self.simulator
        diagram = simulator.get_system()
        context = simulator.get_mutable_context()
        # A fresh default context copied in (SetDefaultContext alone leaves the plant's
        # sampled outputs at the last step's values).
        context.SetTimeStateAndParametersFrom(diagram.CreateDefaultContext())
        diagram.GetInputPort("action").FixValue(context, self.neutral_action())
        self._truth = _Truth(self.built, self.time_step)
        return simulator

    def _apply_seed(self, context) -> None:
        """The noise of ``self._reseed`` in a reused diagram's context: the seed and IMU
        bias a build of the episode's config would have had as defaults."""
        from diablo_drake.hardware.registry import reseed_sensors

        reseed_sensors(self.built.sensors, self.built.systems, context, self.config,
                       self._reseed)
        for logger in self.built.loggers.values():
            logger.FindMutableLog(context).Clear()

    def _reset_handler(self, simulator, context, seed) -> None:
        # DrakeGymEnv put the context back to its defaults after Initialize: initialise
        # again, so that the estimator and the controllers start from the sensors. (The
        # defaults of a reused diagram are those of its first episode's seed.)
        if self._reseed is not None:
            self._apply_seed(context)
        simulator.Initialize()

    def _plant_context(self, root_context):
        return self.built.plant.GetMyContextFromRoot(root_context)

    def _monitor(self, root_context):
        # At the end of each env step (every simulator step would cost ~10 % more for a
        # termination at most one step earlier).
        steps = root_context.get_time() / self.time_step
        if abs(steps - round(steps)) > 1e-6:
            return EventStatus.Succeeded()
        reason = self._truth.fall(self._plant_context(root_context))
        if reason is not None:
            return EventStatus.ReachedTermination(self.simulator.get_system(),
                                                  f"fell: {reason}")
        return EventStatus.Succeeded()

    def _commanded(self, root_context) -> np.ndarray:
        action = self.simulator.get_system().GetInputPort("action").Eval(root_context)
        return np.clip(action, self._low, self._high)

    def _reward(self, system, root_context) -> float:
        plant_context = self._plant_context(root_context)
        if self._truth.fall(plant_context) is not None:
            return 0.0
        speed, yaw_rate = self._truth.speed_and_yaw_rate(plant_context)
        pitch = self._truth.angles(plant_context)[0]
        cmd = self._commanded(root_context)
        target = cmd[0] if self.target_speed_mps is None else self.target_speed_mps
        cost = (SPEED_WEIGHT * min(1.0, ((speed - target) / SPEED_SCALE_MPS) ** 2)
                + YAW_RATE_WEIGHT * min(1.0, ((yaw_rate - cmd[1]) / YAW_RATE_SCALE_RADPS) ** 2)
                + PITCH_WEIGHT * min(1.0, ((pitch - cmd[3]) / PITCH_SCALE_RAD) ** 2))
        return float(1.0 - cost)

    def _info(self, simulator) -> dict:
        context = simulator.get_context()
        status = simulator.get_system().GetOutputPort("status").Eval(context)
        reason = self._truth.fall(self._plant_context(context))
        return {"seed": self.seed_value, "time_s": float(context.get_time()),
                "fell": reason is not None, "fall_reason": reason or "",
                "safe_mode": bool(status[0] > 0.5)}

    # -- the gymnasium API ---------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """A new episode: Monte Carlo run ``seed`` (see the module docstring)."""
        if seed is not None and (isinstance(seed, bool) or not 0 <= int(seed) < 2**32):
            raise ValueError(f"DiabloEnv.reset: seed={seed!r}: allowed range "
                             f"[0, {2**32 - 1}]")
        gymnasium.Env.reset(self, seed=seed)  # seeds self.np_random (again in DrakeGymEnv)
        self._next_seed = (int(seed) if seed is not None
                           else int(self.np_random.integers(2**32)))
        obs, info = super().reset(seed=seed, options=options)
        return np.array(obs, dtype=np.float64), info

    def step(self, action):
        action = np.asarray(action, dtype=np.float64)
        if action.shape != (len(ACTION_NAMES),) or not np.all(np.isfinite(action)):
            raise ValueError(f"DiabloEnv.step: action={action!r}: expected 4 finite numbers "
                             f"{list(ACTION_NAMES)}")
        if self.render_mode == "human" and self.meshcat is None and self.simulator is not None:
            self._start_meshcat()
        obs, reward, terminated, truncated, info = super().step(action)
        t = self.simulator.get_context().get_time()
        truncated = bool(truncated or (not terminated and t >= self.episode_s - 1e-9))
        return (np.array(obs, dtype=np.float64), float(reward), bool(terminated), truncated,
                info)

    def _start_meshcat(self) -> None:
        """The human mode's Meshcat, at the first step: the episode (not stepped yet) is
        built again with it, from the seed it was reset with."""
        from pydrake.geometry import StartMeshcat

        self.meshcat = StartMeshcat()
        self._next_seed = self.seed_value
        super().reset()

    def render(self):
        if self.render_mode is None:
            gymnasium.logger.warn("DiabloEnv.render: render_mode is None (use 'human' for "
                                  "Meshcat)")
            return None
        if self.meshcat is None:  # the human mode's Meshcat starts at the first step
            return None
        return super().render()


def register() -> None:
    """Register :data:`ENV_ID` with gymnasium (done on import of this module)."""
    if ENV_ID not in gymnasium.registry:
        gymnasium.register(id=ENV_ID, entry_point="diablo_drake.gym:DiabloEnv",
                           disable_env_checker=False)


register()

__all__ = ["ENV_ID", "ActionToCommand", "DiabloEnv", "action_bounds", "register"]
