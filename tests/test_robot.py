"""The 3D DIABLO plant: model file, dimensions (Table I), loops, poses, terrain, linearisation,
lumped 2D parameters."""

from __future__ import annotations

import math

import numpy as np
import pytest
from maker_facts import MassProperties
from pydrake.geometry import Box, Cylinder, Role, Sphere
from pydrake.multibody.tree import PdControllerGains
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import EventStatus
from pydrake.systems.primitives import FirstOrderTaylorApproximation

from diablo_drake.model import lumped, robot
from diablo_drake.model.terrain import (
    TERRAIN_DISSIPATION,
    TERRAIN_FRICTION,
    TERRAIN_STIFFNESS,
    TerrainConfig,
)
from diablo_drake.params import Geometry

G = Geometry()
MP = MassProperties()


def _build(**kwargs):
    builder, plant, scene_graph, handles = robot.build_plant(**kwargs)
    diagram = builder.Build()
    root = diagram.CreateDefaultContext()
    return diagram, root, plant, scene_graph, handles, plant.GetMyMutableContextFromRoot(root)


@pytest.fixture(scope="module")
def floating():
    return _build()


def _shape(plant, scene_graph, body, role, name_part, kind):
    inspector = scene_graph.model_inspector()
    ids = (plant.GetCollisionGeometriesForBody(body) if role == Role.kProximity
           else plant.GetVisualGeometriesForBody(body))
    for gid in ids:
        shape = inspector.GetShape(gid)
        if name_part in inspector.GetName(gid) and isinstance(shape, kind):
            return shape, inspector.GetPoseInFrame(gid)
    raise AssertionError(f"no {kind.__name__} '{name_part}' on {body.name()}")


def _head_top_z(plant, scene_graph, handles, context):
    box, X_HG = _shape(plant, scene_graph, handles.head, Role.kProximity, "head_box", Box)
    X_WH = plant.EvalBodyPoseInWorld(context, handles.head)
    return (X_WH @ X_HG).translation()[2] + box.depth() / 2


# --------------------------------------------------------------------------------------------
# Model file
# --------------------------------------------------------------------------------------------
def test_names_actuators_and_constraints(floating):
    _, _, plant, _, h, _ = floating
    assert set(h.actuators) == {f"{s}_{j}" for s in robot.SIDES for j in ("hip", "knee", "wheel")}
    for name, act in h.actuators.items():
        assert act.name() == name
        assert act.joint().name() == f"{name}_joint"
        assert act.effort_limit() == pytest.approx(17.0)
    assert plant.num_actuators() == 6
    assert len(h.ball_constraints) == 2 and plant.num_constraints() == 2
    assert h.imu.body().name() == "head"
    np.testing.assert_allclose(h.imu.GetFixedPoseInBodyFrame().translation(), 0.0)
    # every sagittal joint turns about the robot's +y (both sides), hip at (0, +-0.18755, 0)
    context = plant.CreateDefaultContext()
    for side, sign in (("left", 1), ("right", -1)):
        leg = h.leg(side)
        for joint in (leg.hip, leg.knee, leg.knee_passive, leg.wheel, leg.coupler):
            R_HJ = plant.CalcRelativeRotationMatrix(context, h.head.body_frame(),
                                                    joint.frame_on_child())
            np.testing.assert_allclose(R_HJ @ joint.revolute_axis(), [0, 1, 0], atol=1e-12)
        np.testing.assert_allclose(robot.hip_position_in_head(h, side),
                                   [0, sign * G.hip_offset_y_m, 0], atol=1e-12)


def test_mass_properties_follow_params(floating):
    _, _, plant, _, h, context = floating
    assert plant.CalcTotalMass(context) == pytest.approx(22.90, abs=1e-3)
    assert plant.CalcTotalMass(context) == pytest.approx(MP.total_mass(), abs=1e-9)
    pairs = [(h.head, MP.head, 1), (h.battery, MP.battery, 1)]
    for side, sign in (("left", 1), ("right", -1)):
        leg = h.leg(side)
        pairs += [(leg.hip_link, MP.hip_motor_link, sign), (leg.thigh, MP.thigh, sign),
                  (leg.shin, MP.shin, sign), (leg.coupler_link, MP.coupler, sign),
                  (leg.wheel_link, MP.wheel, sign)]
    pairs += [(b, MP.roller, 1) for b in h.roller_links.values()]
    for body, inr, sign in pairs:
        M = body.default_spatial_inertia()
        assert M.get_mass() == pytest.approx(inr.mass, rel=1e-12), body.name()
        com = np.array(inr.com) * [1, 1, sign]  # lateral (link z) component mirrors
        np.testing.assert_allclose(M.get_com(), com, atol=1e-12, err_msg=body.name())
        ixx, iyy, izz, ixy, ixz, iyz = inr.inertia
        expect = np.array([[ixx, ixy, sign * ixz], [ixy, iyy, sign * iyz],
                           [sign * ixz, sign * iyz, izz]])
        I_com = M.Shift(M.get_com()).CalcRotationalInertia().CopyToFullMatrix3()
        np.testing.assert_allclose(I_com, expect, atol=1e-10,
                                   err_msg=body.name())
    # "inboard stays inboard": the hip-motor link's CoM lies between the hips on both sides
    robot.standing_state(plant, context, h, 0.2)
    for side in robot.SIDES:
        body = h.leg(side).hip_link
        M = plant.CalcSpatialInertia(context, h.head.body_frame(), [body.index()])
        assert abs(M.get_com()[1]) == pytest.approx(G.hip_offset_y_m + MP.hip_motor_link.com[2])


def test_table_one_dimensions(floating):
    _, _, plant, sg, h, context = floating
    wheel, _ = _shape(plant, sg, h.leg("left").wheel_link, Role.kProximity, "wheel", Sphere)
    assert wheel.radius() == pytest.approx(0.0935, abs=1e-12)
    head_box, _ = _shape(plant, sg, h.head, Role.kProximity, "head_box", Box)
    assert head_box.width() == pytest.approx(0.371, abs=0.01)  # length along x
    # standing: wheel bottom to head top, leg 0.268, rods vertical
    robot.standing_state(plant, context, h, leg_length_m=0.268)
    bottom = min(plant.EvalBodyPoseInWorld(context, h.leg(s).wheel_link).translation()[2]
                 - wheel.radius() for s in robot.SIDES)
    assert bottom == pytest.approx(0.0, abs=1e-12)
    height = _head_top_z(plant, sg, h, context) - bottom
    assert height == pytest.approx(0.491, abs=0.01)
    # width: outer faces of the tyres
    faces = []
    for s in robot.SIDES:
        body = h.leg(s).wheel_link
        tyre, X_BG = _shape(plant, sg, body, Role.kIllustration, "tyre", Cylinder)
        p = plant.EvalBodyPoseInWorld(context, body).translation()
        faces.append(abs(p[1]) + tyre.length() / 2)
    assert sum(faces) == pytest.approx(0.540, abs=0.01)
    # creeping: rollers on the ground to head top
    robot.crawling_state(plant, context, h)
    roller_bottoms = [plant.EvalBodyPoseInWorld(context, b).translation()[2] - G.roller_radius_m
                      for b in h.roller_links.values()]
    np.testing.assert_allclose(roller_bottoms, 0.0, atol=1e-12)
    assert _head_top_z(plant, sg, h, context) == pytest.approx(0.260, abs=0.01)
    # link lengths, measured between joint centres on the plant
    robot.standing_state(plant, context, h, leg_length_m=0.15, pendulum_rad=0.2)
    leg = h.leg("left")

    def at(frame, p=(0, 0, 0)):
        return plant.CalcPointsPositions(context, frame, np.array(p), plant.world_frame())[:, 0]

    hip, knee = at(leg.hip.frame_on_child()), at(leg.knee_passive.frame_on_child())
    arm_pin = at(leg.coupler.frame_on_child())
    # the wheel joint sits 0.0537 m outboard (+y on the left); back into the leg's plane
    wheel_axis = at(leg.wheel.frame_on_child()) - np.array([0, G.wheel_offset_y_m, 0])
    shin_pin = at(leg.shin.body_frame(), [G.arm_length_m, 0, 0])
    assert np.linalg.norm(arm_pin - hip) == pytest.approx(0.090, abs=1e-9)  # L1
    assert np.linalg.norm(knee - hip) == pytest.approx(0.140, abs=1e-9)  # L2
    assert np.linalg.norm(shin_pin - arm_pin) == pytest.approx(0.140, abs=1e-9)  # L3
    assert np.linalg.norm(wheel_axis - knee) == pytest.approx(0.140, abs=1e-9)  # L4


# --------------------------------------------------------------------------------------------
# Poses
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("planar", [False, True])
@pytest.mark.parametrize("L,theta,pitch,x", [(0.20, 0.0, 0.0, 0.0), (0.12, 0.3, -0.2, 0.5),
                                             (0.268, -0.4, 0.6, -1.0), (0.06, 0.1, 0.0, 0.0)])
def test_standing_state_is_on_the_ground_and_closed(planar, L, theta, pitch, x):
    _, _, plant, _, h, context = _build(planar=planar)
    robot.standing_state(plant, context, h, leg_length_m=L, pendulum_rad=theta, pitch_rad=pitch,
                         x_m=x)
    assert robot.head_pitch(plant, context, h) == pytest.approx(pitch, abs=1e-12)
    for side in robot.SIDES:
        p = plant.EvalBodyPoseInWorld(context, h.leg(side).wheel_link).translation()
        assert p[2] - G.wheel_radius_m == pytest.approx(0.0, abs=1e-12)
        assert p[0] == pytest.approx(x, abs=1e-12)
        assert robot.loop_closure_error(plant, context, h, side) < 1e-12
        assert robot.leg_from_plant(plant, context, h, side) == pytest.approx((L, theta), abs=1e-12)
    assert not plant.GetVelocities(context).any()


def test_crouched_and_crawling_states(floating):
    _, _, plant, _, h, context = floating
    robot.crouched_state(plant, context, h)
    assert robot.leg_from_plant(plant, context, h, "left")[0] == pytest.approx(0.06, abs=1e-12)
    robot.crawling_state(plant, context, h)
    for side in robot.SIDES:
        leg = h.leg(side)
        assert leg.knee.get_angle(context) == pytest.approx(G.knee_angle_crawl_rad)
        z = plant.EvalBodyPoseInWorld(context, leg.wheel_link).translation()[2]
        assert z - G.wheel_radius_m == pytest.approx(0.0, abs=1e-12)  # wheels just touch too
        assert robot.loop_closure_error(plant, context, h, side) < 1e-12
    assert robot.head_pitch(plant, context, h) == pytest.approx(0.0, abs=1e-12)


def test_no_initial_jump_standing(floating):
    """Zero torque from the standing pose: the first 20 ms move the head by well under 1 mm
    upward (no spring-loaded start), and the loops stay closed."""
    diagram, root, plant, _, h, context = floating
    robot.standing_state(plant, context, h, leg_length_m=0.2)
    plant.get_actuation_input_port().FixValue(context, np.zeros(6))
    z0 = plant.EvalBodyPoseInWorld(context, h.head).translation()[2]
    sim = Simulator(diagram, root)
    sim.AdvanceTo(0.02)
    z1 = plant.EvalBodyPoseInWorld(context, h.head).translation()[2]
    assert z1 - z0 < 2e-4
    assert max(robot.loop_closure_error(plant, context, h, s) for s in robot.SIDES) < 1e-6


# --------------------------------------------------------------------------------------------
# Simulations
# --------------------------------------------------------------------------------------------
def test_passive_sim_keeps_loops_closed():
    """Head welded 0.6 m up, legs bent and let go (zero torque) for 2 s: they swing onto the
    knee's straight-most limit. The loop stays closed and the passive joints follow the
    parallelogram: knee_passive = -knee, coupler = knee."""
    diagram, root, plant, _, h, context = _build(floating_base=False, terrain=None)
    plant.get_actuation_input_port().FixValue(context, np.zeros(6))
    for side, hip in (("left", 0.4), ("right", -0.3)):
        robot.set_leg(plant, context, h, side, hip_rad=hip, knee_rad=-1.5)
    worst = {"loop": 0.0, "relation": 0.0}

    def monitor(root_context):
        c = plant.GetMyContextFromRoot(root_context)
        for side in robot.SIDES:
            leg = h.leg(side)
            knee = leg.knee.get_angle(c)
            worst["loop"] = max(worst["loop"], robot.loop_closure_error(plant, c, h, side))
            worst["relation"] = max(worst["relation"], abs(leg.knee_passive.get_angle(c) + knee),
                                    abs(leg.coupler.get_angle(c) - knee))
        return EventStatus.Succeeded()

    sim = Simulator(diagram, root)
    sim.set_monitor(monitor)
    sim.AdvanceTo(2.0)
    assert worst["loop"] < 1e-5
    assert worst["relation"] < 1e-3
    for side in robot.SIDES:  # it moved: the knees reached their straight-most limit
        assert h.leg(side).knee.get_angle(context) == pytest.approx(G.knee_angle_standing_rad,
                                                                    abs=1e-3)


def test_open_loop_option():
    _, _, plant, _, h, _ = _build(loop_closure=False, floating_base=False, terrain=None)
    assert plant.num_constraints() == 0 and h.ball_constraints == {}
    assert h.leg("left").ball_constraint is None


def _crawl_sim(hold_legs: bool):
    builder, plant, _, h = robot.build_plant(finalize=False)
    if hold_legs:
        for side in robot.SIDES:
            for j in ("hip", "knee"):
                h.leg(side).actuators[j].set_controller_gains(PdControllerGains(p=200.0, d=5.0))
    plant.Finalize()
    diagram = builder.Build()
    root = diagram.CreateDefaultContext()
    context = plant.GetMyMutableContextFromRoot(root)
    robot.crawling_state(plant, context, h)
    plant.get_actuation_input_port().FixValue(context, np.zeros(6))
    if hold_legs:
        indices = plant.GetJointActuatorIndices(h.model_instance)
        acts = [plant.get_joint_actuator(i) for i in indices]
        q_d = [a.joint().GetOnePosition(context) for a in acts]
        plant.get_desired_state_input_port(h.model_instance).FixValue(
            context, np.concatenate([q_d, np.zeros(len(acts))]))
    p0 = plant.EvalBodyPoseInWorld(context, h.head).translation().copy()
    Simulator(diagram, root).AdvanceTo(1.0)
    return plant.EvalBodyPoseInWorld(context, h.head).translation() - p0


def test_crawling_pose_rests_on_its_rollers():
    """Wheels free (zero torque). With the hip and knee motors holding their angles (the
    drivers' position hold, zero feed-forward torque) the robot stays put. With all six
    torques zero the head still rests on its rollers (drop < 5 mm), but the folded legs are
    not a rest state (see crawling_state): they swing back and push the head along."""
    held = _crawl_sim(hold_legs=True)
    assert -held[2] < 5e-3 and abs(held[0]) < 1e-2 and abs(held[1]) < 1e-2
    limp = _crawl_sim(hold_legs=False)
    assert -limp[2] < 5e-3


# --------------------------------------------------------------------------------------------
# Terrain
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("field,value", [("kind", "hill"), ("angle_deg", 0.0),
                                         ("angle_deg", 75.0), ("height_m", -0.01),
                                         ("side", "middle"), ("start_x_m", float("nan")),
                                         ("length_m", 0.0)])
def test_terrain_rejects_bad_values(field, value):
    with pytest.raises(ValueError, match=field):
        TerrainConfig(**{field: value})


def _terrain_distance(scene_graph, root, handles, x, y, z):
    """Signed distance from (x, y, z) to the nearest terrain geometry."""
    query = scene_graph.get_query_output_port().Eval(scene_graph.GetMyContextFromRoot(root))
    return min(r.distance for r in query.ComputeSignedDistanceToPoint([x, y, z])
               if r.id_G in handles.terrain_geometry_ids)


def _on_surface(scene_graph, root, handles, x, y, z):
    return (abs(_terrain_distance(scene_graph, root, handles, x, y, z)) < 1e-9
            and _terrain_distance(scene_graph, root, handles, x, y, z + 0.01) > 0.005)


def test_slope_and_step_terrain():
    h_m = 0.08
    _, root, _, sg, h, _ = _build(
        terrain=TerrainConfig(kind="slope", side="left", start_x_m=1.0, height_m=h_m))
    y = G.hip_offset_y_m + G.wheel_offset_y_m
    run = h_m / math.tan(math.radians(30))
    for x, z_left in ((0.5, 0.0), (1.0 + run / 2, h_m / 2), (1.0 + run + 0.7, h_m),
                      (1.0 + 2 * run + 1.5 - run / 4, h_m / 4), (5.0, 0.0)):
        assert _on_surface(sg, root, h, x, y, z_left), x
        assert _on_surface(sg, root, h, x, -y, 0.0), x  # the other track stays flat
    _, root, _, sg, h, _ = _build(terrain=TerrainConfig(kind="step"))
    for yy in (y, -y):
        assert _on_surface(sg, root, h, 1.2, yy, 0.08)
        assert _on_surface(sg, root, h, 0.9, yy, 0.0)


# A plant with the slope terrain (the ground's half space and three boxes), in a context: the
# scene graph's geometries reach the proximity engine with the context.
_SLOPE_IN_A_CONTEXT = """
from pydrake.multibody.plant import AddMultibodyPlant
from pydrake.systems.framework import DiagramBuilder
from diablo_drake.model import robot
from diablo_drake.model.terrain import TerrainConfig
builder = DiagramBuilder()
if {ours}:
    plant, _ = AddMultibodyPlant(robot.make_plant_config(), robot.make_scene_graph_config(),
                                 builder)
else:  # Drake's default scene graph config
    plant, _ = AddMultibodyPlant(robot.make_plant_config(), builder)
robot.add_diablo(plant, terrain=TerrainConfig(kind="slope", height_m=0.08))
plant.Finalize()
builder.Build().CreateDefaultContext()
print("built")
"""


@pytest.mark.parametrize("ours", [True, False])
def test_the_half_space_warning_comes_only_with_drakes_defaults(ours):
    import subprocess
    import sys

    run = subprocess.run([sys.executable, "-c", _SLOPE_IN_A_CONTEXT.format(ours=ours)],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 0 and "built" in run.stdout, run.stderr
    assert ("half spaces are not currently supported" in run.stderr) is not ours, run.stderr


def test_ground_keeps_its_point_contact_material(floating):
    _, _, plant, scene_graph, _, _ = floating
    inspector = scene_graph.model_inspector()
    ground = [g for g in plant.GetCollisionGeometriesForBody(plant.world_body())
              if inspector.GetName(g).endswith("ground")]
    props = inspector.GetProximityProperties(ground[0])
    assert props.GetProperty("material", "point_contact_stiffness") == TERRAIN_STIFFNESS
    assert (props.GetProperty("material", "hunt_crossley_dissipation")
            == TERRAIN_DISSIPATION)
    friction = props.GetProperty("material", "coulomb_friction")
    assert (friction.static_friction(), friction.dynamic_friction()) == TERRAIN_FRICTION
    assert not props.HasProperty("hydroelastic", "resolution_hint")
    assert not props.HasProperty("hydroelastic", "hydroelastic_modulus")


# --------------------------------------------------------------------------------------------
# Linearisation
# --------------------------------------------------------------------------------------------
def test_linearization_build_at_standing():
    diagram, root, plant, _, h, context = _build(linearization=True)
    robot.standing_state(plant, context, h, leg_length_m=0.2)
    plant.get_actuation_input_port().FixValue(context, np.zeros(6))
    lin = FirstOrderTaylorApproximation(diagram, root)
    n = plant.num_positions() + plant.num_velocities()
    assert lin.A().shape == (n, n) and np.isfinite(lin.A()).all()
    assert lin.time_period() == pytest.approx(1e-3)


# --------------------------------------------------------------------------------------------
# Lumped 2D parameters
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("L,pitch", [(0.2, 0.0), (0.1, 0.0), (0.268, 0.0), (0.15, 0.3)])
def test_lumped_parameters(floating, L, pitch):
    p = lumped.lumped_planar_parameters(L, pitch)
    assert p["m_head"] == pytest.approx(MP.head.mass + MP.battery.mass + 4 * MP.roller.mass)
    assert p["m_leg"] == pytest.approx(
        2 * (MP.hip_motor_link.mass + MP.thigh.mass + MP.shin.mass + MP.coupler.mass))
    assert p["m_wheel"] == pytest.approx(2 * MP.wheel.mass)
    assert p["I_wheel"] == pytest.approx(2 * MP.wheel.inertia[2])
    assert p["R"] == pytest.approx(G.wheel_radius_m) and p["g"] == pytest.approx(9.81)
    assert p["L"] == pytest.approx(L, abs=1e-12)
    # head CoM: params' numbers, rollers included (independent sum)
    parts = [(MP.head.mass, MP.head.com), (MP.battery.mass, MP.battery.com)]
    parts += [(MP.roller.mass, [x, 0.0, G.roller_z_m]) for x in G.roller_x_m for _ in (0, 1)]
    com = sum(m * np.array(c) for m, c in parts) / sum(m for m, _ in parts)
    assert p["l"] * math.cos(p["phi"]) == pytest.approx(com[0], abs=1e-12)
    assert p["l"] * math.sin(p["phi"]) == pytest.approx(com[2], abs=1e-12)
    # The whole 3D robot's CoM at standing equals the 2D model's, from the lumped numbers
    _, _, plant, _, h, context = floating
    robot.standing_state(plant, context, h, leg_length_m=L, pitch_rad=pitch)
    c3d = plant.CalcCenterOfMassPositionInWorld(context, [h.model_instance])
    R, m_w, m_l, m_h = p["R"], p["m_wheel"], p["m_leg"], p["m_head"]
    z2d = (m_w * R + m_l * (R + L - p["L_w"])
           + m_h * (R + L + p["l"] * math.sin(p["phi"] - pitch))) / (m_w + m_l + m_h)
    x2d = (m_l * p["leg_com_perp_m"] + m_h * p["l"] * math.cos(p["phi"] - pitch)) / (
        m_w + m_l + m_h)
    assert c3d[2] == pytest.approx(z2d, abs=1e-6)
    assert c3d[0] == pytest.approx(x2d, abs=1e-6)
    assert 0.0 < p["L_w"] < L and p["I_leg"] > 0 and p["I_head"] > 0
