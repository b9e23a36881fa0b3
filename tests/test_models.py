"""Tests of the WAM and BarrettHand SDF models (real Drake, no mocks)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
from pydrake.geometry import (
    AddCompliantHydroelasticProperties,
    AddContactMaterial,
    Box,
    ProximityProperties,
)
from pydrake.math import RigidTransform
from pydrake.multibody.plant import (
    AddMultibodyPlant,
    CalcContactFrictionFromSurfaceProperties,
    CoulombFriction,
    MultibodyPlant,
    MultibodyPlantConfig,
)
from pydrake.multibody.tree import RevoluteJoint, SpatialInertia
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from rockgrasp_drake.description import models
from rockgrasp_drake.station.materials import ROCK_FRICTION
from rockgrasp_drake.station.torque_switch import TorqueSwitch

# Standard DH table written out again from docs/robot_facts.md §1.1 (independent of models.WAM_DH).
DH_TABLE = [
    (0.0, -np.pi / 2, 0.0),
    (0.0, np.pi / 2, 0.0),
    (0.045, -np.pi / 2, 0.55),
    (-0.045, np.pi / 2, 0.0),
    (0.0, -np.pi / 2, 0.30),
    (0.0, np.pi / 2, 0.0),
    (0.0, 0.0, 0.0609),
]


def dh(a: float, alpha: float, d: float, theta: float) -> np.ndarray:
    """Standard (Spong) DH transform Rz(theta) Tz(d) Tx(a) Rx(alpha)."""
    ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    return np.array(
        [
            [ct, -st * ca, st * sa, a * ct],
            [st, ct * ca, -ct * sa, a * st],
            [0.0, sa, ca, d],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def numpy_wam_fk(q: np.ndarray) -> list[np.ndarray]:
    """Poses of DH frames 1..7 in the base (mounting-face) frame."""
    T = np.eye(4)
    T[2, 3] = 0.346
    poses = []
    for (a, alpha, d), qi in zip(DH_TABLE, q, strict=True):
        T = T @ dh(a, alpha, d, qi)
        poses.append(T.copy())
    return poses


def make_plant(time_step: float = 0.0, **config):
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlant(
        MultibodyPlantConfig(time_step=time_step, **config), builder
    )
    return builder, plant, scene_graph


# ------------------------------------------------------------------------------ parsing --


def test_both_models_parse_through_package_map():
    _, plant, _ = make_plant()
    wam = models.add_wam(plant, "left")
    hand = models.add_bh8(plant, "left")
    wam_r = models.add_wam(plant, "right")
    assert plant.GetModelInstanceName(wam) == "left::wam7"
    assert plant.GetModelInstanceName(hand) == "left::bh8"
    assert plant.GetModelInstanceName(wam_r) == "right::wam7"
    assert models.MODELS_PACKAGE_XML.is_file()
    plant.Finalize()
    # Package map resolves the URLs to the files in the repository.
    parser = models.make_parser(MultibodyPlant(0.0))
    path = parser.package_map().GetPath(models.MODELS_PACKAGE_NAME)
    assert (models.MODELS_DIR / "wam" / "wam7.sdf").samefile(f"{path}/wam/wam7.sdf")
    # A plant without a SceneGraph (a controller's model) parses both, skipping geometry.
    bare = MultibodyPlant(0.0)
    models.add_wam(bare)
    models.add_bh8(bare)
    bare.Finalize()
    assert bare.num_positions() == 2 * 7 + 7 + 8  # Two free bases (7 each) + arm + hand.


def test_wam_joints_limits_and_actuators():
    _, plant, _ = make_plant(1e-3)
    wam = models.add_wam(plant)
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName(models.WAM_BASE_BODY, wam))
    plant.Finalize()
    assert plant.num_positions(wam) == 7
    assert plant.num_actuators(wam) == 7
    for i, name in enumerate(models.WAM_JOINTS):
        joint = plant.GetJointByName(name, wam)
        assert isinstance(joint, RevoluteJoint)
        np.testing.assert_allclose(joint.position_lower_limits(), models.WAM_LOWER_LIMITS[i])
        np.testing.assert_allclose(joint.position_upper_limits(), models.WAM_UPPER_LIMITS[i])
        np.testing.assert_allclose(joint.velocity_upper_limits(), 2.0)
        assert joint.default_damping() > 0
    # Manual stops (docs/robot_facts.md §1.3) inset by 0.05 rad.
    stops_lo = np.array([-2.6, -2.0, -2.8, -0.9, -4.76, -1.6, -3.0])
    stops_hi = np.array([2.6, 2.0, 2.8, 3.1, 1.24, 1.6, 3.0])
    np.testing.assert_allclose(models.WAM_LOWER_LIMITS, stops_lo + 0.05)
    np.testing.assert_allclose(models.WAM_UPPER_LIMITS, stops_hi - 0.05)
    actuator_names = [
        plant.get_joint_actuator(i).name() for i in plant.GetJointActuatorIndices(wam)
    ]
    assert actuator_names == list(models.WAM_ACTUATORS)
    efforts = [plant.get_joint_actuator(i).effort_limit() for i in plant.GetJointActuatorIndices()]
    np.testing.assert_allclose(efforts, [62.6, 84.0, 50.0, 26.8, 6.9, 6.9, 1.36])
    # Every joint has reflected rotor inertia (J1 and J2 from the UW table, §1.4).
    reflected = [
        plant.get_joint_actuator(i).default_reflected_inertia()
        for i in plant.GetJointActuatorIndices()
    ]
    np.testing.assert_allclose(reflected[:2], [0.205190, 0.094428], rtol=1e-4)
    assert min(reflected) > 5e-4
    assert plant.GetFrameByName(models.WAM_TOOL_FRAME, wam).body().name() == "wam_link7"


def test_wam_masses_from_libbarrett():
    _, plant, _ = make_plant()
    wam = models.add_wam(plant)
    plant.Finalize()
    masses = [plant.GetBodyByName(n, wam).default_mass() for n in models.WAM_LINKS]
    np.testing.assert_allclose(
        masses, [10.7677, 3.8749, 1.8023, 2.1727, 0.3566, 0.4092, 0.0755], rtol=1e-9
    )
    for name in models.WAM_LINKS:
        M: SpatialInertia = plant.GetBodyByName(name, wam).default_spatial_inertia()
        assert M.IsPhysicallyValid()


# ----------------------------------------------------------------------- kinematics ------


def test_wam_forward_kinematics_matches_dh_product():
    _, plant, _ = make_plant()
    wam = models.add_wam(plant)
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName(models.WAM_BASE_BODY, wam))
    plant.Finalize()
    context = plant.CreateDefaultContext()
    rng = np.random.default_rng(20140727)
    configurations = [
        np.zeros(7),
        models.WAM_HOME_Q,
        np.array([0.3, -0.7, 1.1, 1.5, -2.0, 0.8, -1.2]),
    ]
    configurations += [
        rng.uniform(models.WAM_LOWER_LIMITS, models.WAM_UPPER_LIMITS) for _ in range(4)
    ]
    for q in configurations:
        plant.SetPositions(context, wam, q)
        expected = numpy_wam_fk(q)
        for i, T in enumerate(expected):
            X = plant.GetFrameByName(f"wam_link{i + 1}", wam).CalcPoseInWorld(context)
            np.testing.assert_allclose(X.GetAsMatrix4(), T, atol=1e-9, rtol=0)
        X_tool = plant.GetFrameByName(models.WAM_TOOL_FRAME, wam).CalcPoseInWorld(context)
        T_tool = expected[-1] @ RigidTransform([0, 0, 0.0719 - 0.0609]).GetAsMatrix4()
        np.testing.assert_allclose(X_tool.GetAsMatrix4(), T_tool, atol=1e-9, rtol=0)


def test_hand_on_arm_frames_at_zero():
    _, plant, _ = make_plant()
    wam = models.add_wam(plant)
    hand = models.add_bh8(plant)
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName(models.WAM_BASE_BODY, wam))
    plant.WeldFrames(
        plant.GetFrameByName(models.WAM_TOOL_FRAME, wam),
        plant.GetFrameByName(models.HAND_BASE_BODY, hand),
    )
    plant.Finalize()
    context = plant.CreateDefaultContext()
    X_palm = plant.GetFrameByName(models.HAND_PALM_FRAME, hand).CalcPoseInWorld(context)
    # Straight arm: 0.346 + 0.55 + 0.30 + 0.0719 (wrist → hand base) + 0.08 (palm surface).
    np.testing.assert_allclose(X_palm.translation(), [0, 0, 1.3479], atol=1e-12)
    # Thumb F3 lies on +x of the palm frame, F1/F2 on -x at y = ±25 mm.
    p_P = {
        k: X_palm.inverse()
        @ plant.GetFrameByName(f"bh_f{k}_proximal", hand).CalcPoseInWorld(context).translation()
        for k in (1, 2, 3)
    }
    np.testing.assert_allclose(p_P[3], [0.05, 0, 0.0754 - 0.08], atol=1e-12)
    np.testing.assert_allclose(p_P[1], [-0.05, 0.025, 0.0754 - 0.08], atol=1e-12)
    np.testing.assert_allclose(p_P[2], [-0.05, -0.025, 0.0754 - 0.08], atol=1e-12)


def test_self_collision_filter_removes_arm_self_contacts():
    def count_pairs(apply_filter: bool) -> int:
        builder, plant, scene_graph = make_plant()
        wam = models.add_wam(plant)
        plant.WeldFrames(plant.world_frame(), plant.GetFrameByName(models.WAM_BASE_BODY, wam))
        plant.Finalize()
        if apply_filter:
            models.exclude_arm_self_collisions(plant, scene_graph, wam)
        diagram = builder.Build()
        context = diagram.CreateDefaultContext()
        plant_context = plant.GetMyContextFromRoot(context)
        plant.SetPositions(plant_context, wam, models.WAM_HOME_Q)
        query = plant.get_geometry_query_input_port().Eval(plant_context)
        return len(query.ComputePointPairPenetration())

    assert count_pairs(False) > 0  # The folded home pose self-intersects the primitive shapes.
    assert count_pairs(True) == 0


# ----------------------------------------------------------------------------- hand -------


def test_hand_joints_limits_and_actuators():
    _, plant, _ = make_plant(1e-3, discrete_contact_approximation="sap")
    hand = models.add_bh8(plant)
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName(models.HAND_BASE_BODY, hand))
    plant.Finalize()
    assert plant.num_positions(hand) == 8
    limits = {
        **dict.fromkeys(models.HAND_SPREAD_JOINTS, models.HAND_SPREAD_LIMITS),
        **dict.fromkeys(models.HAND_PROXIMAL_JOINTS, (0.0, 2.44)),
        **dict.fromkeys(models.HAND_DISTAL_JOINTS, (0.0, 0.84)),
    }
    for name, (lo, hi) in limits.items():
        joint = plant.GetJointByName(name, hand)
        assert isinstance(joint, RevoluteJoint)
        np.testing.assert_allclose(joint.position_lower_limits(), lo)
        np.testing.assert_allclose(joint.position_upper_limits(), hi)
    actuators = [plant.get_joint_actuator(i) for i in plant.GetJointActuatorIndices(hand)]
    assert [a.name() for a in actuators] == list(models.HAND_ACTUATORS)
    assert all(a.has_controller() for a in actuators)
    efforts = {a.name(): a.effort_limit() for a in actuators}
    # One motor per finger, the same on all three: the same torque, and the damping that caps
    # the free closing speed at 2.5 rad/s.
    assert len(set(models.HAND_PROXIMAL_MOTOR_TORQUES)) == 1
    for name, tau in zip(
        models.HAND_PROXIMAL_JOINTS, models.HAND_PROXIMAL_MOTOR_TORQUES, strict=True
    ):
        damping = plant.GetJointByName(name, hand).default_damping()
        assert tau / damping == pytest.approx(2.5)
    # The worm holds far more than the motor presses with (its holding strength).
    assert min(efforts[n] for n in models.HAND_PROXIMAL_JOINTS) > 2 * max(
        models.HAND_PROXIMAL_MOTOR_TORQUES
    )
    np.testing.assert_allclose(
        [efforts[n] for n in models.HAND_PROXIMAL_JOINTS], models.HAND_PROXIMAL_EFFORT_LIMITS
    )
    np.testing.assert_allclose(
        [efforts[n] for n in models.HAND_DISTAL_JOINTS], models.HAND_DISTAL_EFFORT_LIMITS
    )
    # One coupler: F2's spread (the distal joints are actuated, driven by the TorqueSwitch).
    assert plant.num_constraints() == 1
    total = sum(
        plant.GetBodyByName(b.name(), hand).default_mass()
        for b in (plant.get_body(i) for i in plant.GetBodyIndices(hand))
    )
    assert total == pytest.approx(0.58875 + 3 * 0.179)


@dataclass
class HandSim:
    """A hand welded to the world, driven through its TorqueSwitch like the station's."""

    plant: MultibodyPlant
    hand: object
    box_body: object
    switch: TorqueSwitch
    simulator: Simulator
    ctx: object  # the plant's context

    def command(self, q_desired: np.ndarray) -> None:
        """Fix the hand's motor command (``HAND_COMMANDED`` positions, zero velocities)."""
        switch_ctx = self.switch.GetMyMutableContextFromRoot(self.simulator.get_mutable_context())
        self.switch.GetInputPort("command").FixValue(
            switch_ctx, np.concatenate([q_desired, np.zeros(len(q_desired))])
        )
        nu = self.plant.num_actuators(self.hand)
        self.plant.get_actuation_input_port(self.hand).FixValue(self.ctx, np.zeros(nu))

    def breakaway(self) -> np.ndarray:
        root = self.simulator.get_context()
        return self.switch.GetOutputPort("breakaway").Eval(self.switch.GetMyContextFromRoot(root))

    def q(self, name: str) -> float:
        return self.plant.GetJointByName(name, self.hand).get_angle(self.ctx)


def build_hand_sim(time_step: float, box: tuple[np.ndarray, np.ndarray, bool] | None = None):
    """A hand welded to the world (z up), SAP, hydroelastic_with_fallback, gravity on.

    ``box`` = (size, centre, compliant): a box welded to the world, either point contact
    (fallback against the rigid-hydroelastic fingers) or compliant hydroelastic like the rocks.
    """
    builder, plant, scene_graph = make_plant(
        time_step,
        discrete_contact_approximation="sap",
        contact_model="hydroelastic_with_fallback",
    )
    hand = models.add_bh8(plant)
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName(models.HAND_BASE_BODY, hand))
    box_body = None
    if box is not None:
        size, center, compliant = box
        box_body = plant.AddRigidBody(
            "obstacle",
            plant.AddModelInstance("obstacle"),
            SpatialInertia.SolidBoxWithMass(1.0, *size),
        )
        props = ProximityProperties()
        AddContactMaterial(friction=CoulombFriction(0.6, 0.5), properties=props)
        if compliant:
            AddCompliantHydroelasticProperties(
                resolution_hint=0.01, hydroelastic_modulus=1e7, properties=props
            )
        plant.RegisterCollisionGeometry(box_body, RigidTransform(), Box(*size), "obstacle", props)
        plant.WeldFrames(plant.world_frame(), box_body.body_frame(), RigidTransform(center))
    plant.Finalize()
    models.exclude_arm_self_collisions(plant, scene_graph, hand)
    switch = builder.AddSystem(TorqueSwitch(plant, hand, time_step))
    builder.Connect(plant.get_state_output_port(hand), switch.GetInputPort("hand_state"))
    builder.Connect(switch.GetOutputPort("desired_state"), plant.get_desired_state_input_port(hand))
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    return HandSim(plant, hand, box_body, switch, simulator, plant_context)


def test_pads_on_rock_make_the_published_pair_friction():
    """Drake combines two surfaces' coefficients (2·m1·m2 / (m1 + m2)): every rubber pad of the
    hand against a rock gives the pair's 0.9 / 0.7 of docs/robot_facts.md §4, and every metal
    part its rock-metal 0.4 / 0.35."""
    _builder, plant, scene_graph = make_plant()
    hand = models.add_bh8(plant)
    plant.Finalize()
    inspector = scene_graph.model_inspector()
    rock = CoulombFriction(*ROCK_FRICTION)
    pairs = {}
    for body in plant.GetBodyIndices(hand):
        for geometry in plant.GetCollisionGeometriesForBody(plant.get_body(body)):
            own = inspector.GetProximityProperties(geometry).GetProperty(
                "material", "coulomb_friction"
            )
            pair = CalcContactFrictionFromSurfaceProperties(own, rock)
            pairs[inspector.GetName(geometry)] = (pair.static_friction(), pair.dynamic_friction())
    pads = {name: mu for name, mu in pairs.items() if "proximal" in name or "distal" in name}
    pads["palm"] = next(mu for name, mu in pairs.items() if "palm" in name)
    assert len(pads) == 7
    for name, mu in pads.items():
        np.testing.assert_allclose(mu, (0.9, 0.7), atol=1e-4, err_msg=name)
    metal = [mu for name, mu in pairs.items() if "knuckle" in name or "housing" in name]
    assert len(metal) == 4
    for mu in metal:
        np.testing.assert_allclose(mu, (0.4, 0.35), atol=1e-4)


def test_hand_distal_follows_one_third_of_proximal_in_free_space():
    sim = build_hand_sim(2e-3)
    targets = np.array([0.0, 1.2, 0.9, 1.5])
    sim.command(targets)
    for t in (0.1, 0.3, 1.0):  # Check during the motion and at the end.
        sim.simulator.AdvanceTo(t)
        # Moving at up to 2.5 rad/s the distal PD lags by damping·v/kp ≈ 0.013 rad.
        tol = 2e-3 if t == 1.0 else 0.02
        for prox, dist in zip(models.HAND_PROXIMAL_JOINTS, models.HAND_DISTAL_JOINTS, strict=True):
            assert sim.q(dist) == pytest.approx(sim.q(prox) / 3.0, abs=tol), (t, prox)
    final = [sim.q(n) for n in models.HAND_PROXIMAL_JOINTS]
    np.testing.assert_allclose(final, targets[1:], atol=0.02)
    np.testing.assert_array_equal(sim.breakaway(), [0, 0, 0])
    # F2's spread mirrors F1's and both stay at 0.
    s1, s2 = (sim.q(n) for n in models.HAND_SPREAD_JOINTS)
    assert s1 == pytest.approx(0.0, abs=1e-3)
    assert s2 == pytest.approx(s1, abs=1e-4)


def test_spread_coupler_mirrors_f1():
    sim = build_hand_sim(2e-3)
    sim.command(np.array([1.0, 0.0, 0.0, 0.0]))
    sim.simulator.AdvanceTo(0.5)
    s1, s2 = (sim.q(n) for n in models.HAND_SPREAD_JOINTS)
    assert s1 == pytest.approx(1.0, abs=0.02)
    assert s2 == pytest.approx(s1, abs=1e-3)
    # F1 spreads toward +y and F2 toward -y, symmetrically about the x-z plane.
    p1 = sim.plant.GetFrameByName("bh_f1_proximal", sim.hand).CalcPoseInWorld(sim.ctx)
    p2 = sim.plant.GetFrameByName("bh_f2_proximal", sim.hand).CalcPoseInWorld(sim.ctx)
    p1, p2 = p1.translation(), p2.translation()
    assert p1[1] > 0.025 + 0.03 and p2[1] < -0.025 - 0.03
    np.testing.assert_allclose(p1 * [1, -1, 1], p2, atol=1e-3)


@pytest.mark.slow
@pytest.mark.parametrize("compliant", [False, True], ids=["point", "hydroelastic"])
def test_thumb_blocked_at_its_proximal_link_breaks_away_and_curls(compliant: bool):
    # The open thumb F3 lies flat along +x; closing swings its proximal link up through the
    # vertical (q = pi/2) and over the palm. This box sits over the palm just inside F3's
    # flexion axis (x = 0.05), where the proximal link's pad face meets its corner at ~95°.
    size = np.array([0.04, 0.06, 0.04])
    center = np.array([0.015, 0.0, 0.11])
    sim = build_hand_sim(1e-3, box=(size, center, compliant))
    q_cmd = models.HAND_OPEN_Q.copy()
    q_cmd[3] = models.HAND_CLOSED_Q[3]  # Thumb only, aimed at its closed limit.
    sim.command(q_cmd)
    sim.simulator.AdvanceTo(1.5)

    q3 = sim.q("bh_f3_proximal_joint")
    v3 = sim.plant.GetJointByName("bh_f3_proximal_joint", sim.hand).get_angular_rate(sim.ctx)
    assert 1.4 < q3 < 2.44 - 0.5, q3  # Well short of where it goes in free space.
    assert abs(v3) < 5e-3, v3
    # TorqueSwitch breakaway: the stopped proximal link holds and the distal one closes on alone,
    # past the coupled third, as the planner assumes.
    np.testing.assert_array_equal(sim.breakaway(), [0, 0, 1])
    assert sim.q("bh_f3_distal_joint") > q3 / 3.0 + 0.2
    # F1 and F2 were not commanded: still open and engaged.
    assert sim.q("bh_f1_distal_joint") == pytest.approx(0.0, abs=1e-3)
    # Pressing with the thumb's motor torque.
    tau = sim.plant.get_net_actuation_output_port(sim.hand).Eval(sim.ctx)
    prox3 = models.HAND_ACTUATORS.index("bh_f3_proximal_joint")
    assert tau[prox3] == pytest.approx(models.HAND_PROXIMAL_MOTOR_TORQUES[2], rel=1e-3)

    # The finger touches the box and penetration is small.
    query = sim.plant.get_geometry_query_input_port().Eval(sim.ctx)
    box_geometries = set(sim.plant.GetCollisionGeometriesForBody(sim.box_body))
    distances = [
        pair.distance
        for pair in query.ComputeSignedDistancePairwiseClosestPoints(0.01)
        if (pair.id_A in box_geometries) != (pair.id_B in box_geometries)
    ]
    assert distances, "the thumb did not reach the box"
    assert -2e-3 <= min(distances) <= 1e-4
    contacts = sim.plant.get_contact_results_output_port().Eval(sim.ctx)
    n_contacts = contacts.num_point_pair_contacts() + contacts.num_hydroelastic_contacts()
    assert n_contacts >= 1

    # Opening resets the clutch: the finger opens coupled again.
    sim.command(models.HAND_OPEN_Q)
    sim.simulator.AdvanceTo(2.5)
    np.testing.assert_array_equal(sim.breakaway(), [0, 0, 0])
    assert sim.q("bh_f3_proximal_joint") < 0.05
    assert sim.q("bh_f3_distal_joint") == pytest.approx(sim.q("bh_f3_proximal_joint") / 3, abs=2e-3)


def test_a_stopped_finger_is_not_pushed_back_open():
    """The worm is non-backdrivable: a thumb stopped on a box and pulled open with twice its motor
    torque (two fingers pressing a rock against it) stays where it stopped; the motor alone
    would give way at once."""
    size = np.array([0.04, 0.06, 0.04])
    sim = build_hand_sim(1e-3, box=(size, np.array([0.015, 0.0, 0.11]), True))
    q_cmd = models.HAND_OPEN_Q.copy()
    q_cmd[3] = models.HAND_CLOSED_Q[3]
    sim.command(q_cmd)
    sim.simulator.AdvanceTo(1.0)
    stopped = sim.q("bh_f3_proximal_joint")
    assert stopped < 2.44 - 0.5
    joint = sim.plant.GetJointByName("bh_f3_proximal_joint", sim.hand)
    pull = np.zeros(sim.plant.num_velocities())
    pull[joint.velocity_start()] = -2.0 * models.HAND_PROXIMAL_MOTOR_TORQUES[2]
    sim.plant.get_applied_generalized_force_input_port().FixValue(sim.ctx, pull)
    sim.simulator.AdvanceTo(1.5)
    assert sim.q("bh_f3_proximal_joint") == pytest.approx(stopped, abs=0.03)
    # Let go and commanded open, it opens (the ratchet follows it).
    sim.plant.get_applied_generalized_force_input_port().FixValue(sim.ctx, 0.0 * pull)
    sim.command(models.HAND_OPEN_Q)
    sim.simulator.AdvanceTo(2.5)
    assert sim.q("bh_f3_proximal_joint") < 0.05


def test_thumb_closes_to_its_limit_in_free_space():
    sim = build_hand_sim(1e-3)
    q_cmd = models.HAND_OPEN_Q.copy()
    q_cmd[3] = models.HAND_CLOSED_Q[3]
    sim.command(q_cmd)
    sim.simulator.AdvanceTo(0.3)
    # Saturated closing runs at effort / damping = 2.5 rad/s, coupled.
    v3 = sim.plant.GetJointByName("bh_f3_proximal_joint", sim.hand).get_angular_rate(sim.ctx)
    assert v3 == pytest.approx(2.5, rel=0.05)
    np.testing.assert_array_equal(sim.breakaway(), [0, 0, 0])
    sim.simulator.AdvanceTo(1.5)
    assert sim.q("bh_f3_proximal_joint") > 2.4
    # At the proximal limit the distal joint closes on alone, to its own limit.
    np.testing.assert_array_equal(sim.breakaway(), [0, 0, 1])
    assert sim.q("bh_f3_distal_joint") > models.HAND_DISTAL_LIMITS[1] - 0.02


def test_wam_effort_limits_hold_arm_and_hand_against_gravity():
    _, plant, _ = make_plant()
    wam = models.add_wam(plant)
    hand = models.add_bh8(plant)
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName(models.WAM_BASE_BODY, wam))
    plant.WeldFrames(
        plant.GetFrameByName(models.WAM_TOOL_FRAME, wam),
        plant.GetFrameByName(models.HAND_BASE_BODY, hand),
    )
    plant.Finalize()
    context = plant.CreateDefaultContext()
    rng = np.random.default_rng(3)
    worst = np.zeros(7)
    for _ in range(500):
        plant.SetPositions(
            context, wam, rng.uniform(models.WAM_LOWER_LIMITS, models.WAM_UPPER_LIMITS)
        )
        tau_g = plant.GetVelocitiesFromArray(wam, plant.CalcGravityGeneralizedForces(context))
        worst = np.maximum(worst, np.abs(tau_g))
    # Outstretched arm + 1.1 kg hand: about 39 N·m at the shoulder pitch.
    assert worst[1] > 30.0
    assert np.all(worst < 0.8 * models.WAM_EFFORT_LIMITS)
