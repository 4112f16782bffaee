"""The simulated operator guides the tool to the true cut point and lets go.

The robot is driven by a plain hand-guiding controller written here, not by the package's:
a translational admittance with the paper's mass and damping (K_M = 20 kg, K_D = 253 N·s/m),
v = (K_M/Ts · v_prev + f_ext) / (K_M/Ts + K_D), mapped to the arm's joints by damped least
squares, q̇ = J⁺ v, with f_ext from the wrist reading with the gripper's weight removed.
(Pure damping, v = f_ext / K_D, is unstable at Ts = 2 ms: the gripper's own 0.8 kg inertia
enters the reading with a loop gain m / (K_D Ts) ≈ 1.6.)
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from vendemmia.robot.farming_robot import JOINT_NAMES, arm_joint_names
from vendemmia.world.operator import GUIDING, RELEASED, OperatorConfig, minimum_jerk
from vendemmia.world.simulation import VineyardSim, WorldConfig, command
from vendemmia.world.wrist_sensor import WristSensorConfig, gripper_weight_wrench

ARM = "right"
K_D = 253.0
K_M = 20.0


class HandGuiding:
    """Translational hand-guiding admittance on the arm's joints (see module docstring)."""

    def __init__(self, sim: VineyardSim) -> None:
        self.sim = sim
        m = sim.model
        self.cols = [JOINT_NAMES.index(j) for j in arm_joint_names(ARM)]
        self.dofs = m.jnt_dofadr[[m.joint(j).id for j in arm_joint_names(ARM)]]
        self.site = m.site(f"{ARM}_tcp").id
        self.jp = np.zeros((3, m.nv))
        self.v = np.zeros(3)

    def __call__(self, state):
        m, d = self.sim.model, self.sim.data
        reading = state.wrist[ARM]
        rot = reading.sensor_to_world[:3, :3]
        weight, _ = gripper_weight_wrench(m, d, ARM)
        f_ext = -(rot @ reading.force - weight)
        if np.linalg.norm(f_ext) < 1.5:  # dead band against sensor noise
            f_ext = np.zeros(3)
        ts = self.sim.dt
        self.v = (K_M / ts * self.v + f_ext) / (K_M / ts + K_D)
        mujoco.mj_jacSite(m, d, self.jp, None, self.site)
        jac = self.jp[:, self.dofs]
        dq = jac.T @ np.linalg.solve(jac @ jac.T + 1e-4 * np.eye(3), self.v)
        qdot = np.zeros(len(JOINT_NAMES))
        qdot[self.cols] = dq
        return command(qdot)


def test_minimum_jerk_endpoints() -> None:
    a, b = np.zeros(3), np.array([1.0, 2.0, 3.0])
    p0, v0 = minimum_jerk(a, b, 2.0, 0.0)
    p1, v1 = minimum_jerk(a, b, 2.0, 2.0)
    pm, vm = minimum_jerk(a, b, 2.0, 1.0)
    np.testing.assert_allclose(p0, a)
    np.testing.assert_allclose(p1, b)
    np.testing.assert_allclose(pm, 0.5 * b)
    assert np.linalg.norm(v0) == 0.0 and np.linalg.norm(v1) == 0.0
    np.testing.assert_allclose(vm, 1.875 * b / 2.0)


def test_operator_brings_tool_to_cut_point_and_lets_go() -> None:
    config = WorldConfig(wrist_sensor=WristSensorConfig(), operator=OperatorConfig(
        reaction_delay=0.5, tolerance=0.01))
    sim = VineyardSim(config, "occluded", 0)
    controller = HandGuiding(sim)
    state = sim.state()
    assert sim.request_help(ARM)
    seen_guiding = False
    released_at = None
    for _ in range(int(25.0 / sim.dt)):
        state = sim.step(controller(state))
        status = sim.operator.status
        seen_guiding |= status.state == GUIDING
        if status.state == RELEASED:
            released_at = sim.time
            break
    assert seen_guiding
    assert released_at is not None, f"operator still {sim.operator.status.state}"
    status = sim.operator.status
    truth = sim.ground_truth().bunches[status.bunch]
    assert status.bunch == sim.spec.target
    assert status.final_error is not None and status.final_error <= 0.01
    tcp = sim.data.site(f"{ARM}_tcp").xpos
    assert np.linalg.norm(tcp - truth.cut_point) <= 0.015  # the robot coasts a little
    assert status.effort > 0.0 and 0.0 < status.peak_force <= 40.0 + 1e-9
    # After letting go it applies nothing: the wrist reads only weight and noise.
    for _ in range(300):
        state = sim.step(controller(state))
    rot = state.wrist[ARM].sensor_to_world[:3, :3]
    weight, _ = gripper_weight_wrench(sim.model, sim.data, ARM)
    assert np.linalg.norm(rot @ state.wrist[ARM].force - weight) < 1.5
    assert not sim.data.xfrc_applied.any() or np.abs(sim.data.xfrc_applied).max() < 1e-6


def test_absent_operator_never_comes() -> None:
    sim = VineyardSim(scenario="absent", seed=0)
    assert not sim.request_help(ARM)
    for _ in range(500):
        sim.step(command())
    assert sim.operator.status.state == "absent"
    assert np.abs(sim.data.xfrc_applied).max() < 1e-6


def test_operator_config_validation() -> None:
    from vendemmia.errors import InputError

    with pytest.raises(InputError, match="stiffness"):
        OperatorConfig(stiffness=-1.0)
    with pytest.raises(InputError, match="site"):
        OperatorConfig(site="elbow")
