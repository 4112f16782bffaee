"""Grasp and cut: they work only where the tools really are."""

from __future__ import annotations

import mujoco
import numpy as np

from vendemmia.geometry import look_at_rotation
from vendemmia.world.reach import tool_pose
from vendemmia.world.simulation import VineyardSim, command
from vendemmia.world.state import CUT_FAILED, CUT_OK, DROPPED, GRASP_OK, HARVESTED

ARM = "right"
FORWARD = look_at_rotation([1.0, 0.0, 0.0])  # tool x forward, tool z up


def _place(sim: VineyardSim, site: str, target: np.ndarray) -> None:
    q, err, _ = tool_pose(sim.model, sim.data, sim.state().q, ARM, site, target, FORWARD)
    assert err < 1e-3
    sim.set_joint_positions(q)


def _run(sim: VineyardSim, n: int, **flags):
    state = None
    for _ in range(n):
        state = sim.step(command(**flags))
    return state


def _grasp_and_cut(sim: VineyardSim):
    _run(sim, 120, grippers={ARM: True})
    return _run(sim, 150, grippers={ARM: True}, scissors={ARM: True})


def _carry_to(sim: VineyardSim, goal: np.ndarray, steps: int = 2000):
    state = sim.state()
    q_goal, _, _ = tool_pose(sim.model, sim.data, state.q, ARM, "tcp", goal, FORWARD)
    for _ in range(steps):
        v = np.clip(3.0 * (q_goal - state.q), -0.8, 0.8)
        state = sim.step(command(v, grippers={ARM: True}, scissors={ARM: True}))
    return state


def test_grasp_and_cut_at_the_peduncle_then_harvest() -> None:
    sim = VineyardSim(scenario="visible", seed=3)
    target = sim.ground_truth().target_bunch
    _place(sim, "blade", target.cut_point)
    state = _grasp_and_cut(sim)
    kinds = [e.kind for e in state.events]
    assert GRASP_OK in kinds and CUT_OK in kinds
    assert state.held[ARM] == target.index
    # Carry it over the crate and let go: it lands inside and is counted.
    c = sim.spec.container
    state = _carry_to(sim, np.array([c.center[0], c.center[1], c.top_height + 0.3]))
    assert state.held[ARM] == target.index
    state = _run(sim, 1500)
    assert target.index in state.harvested
    assert any(e.kind == HARVESTED and e.bunch == target.index for e in state.events)


def test_cut_fails_with_scissors_3cm_away_and_the_bunch_stays() -> None:
    sim = VineyardSim(scenario="visible", seed=3)
    target = sim.ground_truth().target_bunch
    _place(sim, "blade", target.cut_point + np.array([-0.03, 0.0, 0.0]))
    state = _run(sim, 200, scissors={ARM: True})
    assert [e.kind for e in state.events].count(CUT_FAILED) == 1
    assert CUT_OK not in [e.kind for e in state.events]
    truth = sim.ground_truth().target_bunch
    assert truth.attached
    assert np.linalg.norm(truth.position - target.position) < 0.01  # still hanging


def test_grasp_fails_far_from_the_peduncle() -> None:
    sim = VineyardSim(scenario="visible", seed=3)
    target = sim.ground_truth().target_bunch
    _place(sim, "tcp", target.cut_point + np.array([-0.05, 0.0, 0.0]))
    state = _run(sim, 150, grippers={ARM: True})
    assert state.held[ARM] is None
    assert "grasp_failed" in [e.kind for e in state.events]


def test_bunch_released_elsewhere_is_not_harvested() -> None:
    sim = VineyardSim(scenario="visible", seed=3)
    target = sim.ground_truth().target_bunch
    _place(sim, "blade", target.cut_point)
    _grasp_and_cut(sim)
    state = _run(sim, 1200)  # open the gripper in place: the bunch falls to the ground
    assert target.index not in state.harvested
    assert any(e.kind == DROPPED and e.bunch == target.index for e in state.events)
    assert sim.ground_truth().target_bunch.position[2] < 0.3


def _robot_constraint_rows(sim: VineyardSim) -> int:
    """Constraint rows that are not a bunch hanging from its cane (those come and go as
    the bunches fall asleep)."""
    d, m = sim.data, sim.model
    stems = {m.equality(f"{b.name}_stem").id for b in sim.spec.bunches}
    return sum(1 for i in range(d.nefc)
               if not (d.efc_type[i] == mujoco.mjtConstraint.mjCNSTR_EQUALITY
                       and d.efc_id[i] in stems))


def test_tools_move_as_one_and_rest_off_their_stops() -> None:
    # Each finger has its own servo, commanded alike: they close together (within a micron)
    # and reach the closed position; at either end of their travel the tools stay off their
    # joint stops, so the robot adds no constraint to solve (once the bunches sleep, none is
    # left).
    sim = VineyardSim(scenario="visible", seed=2)
    for _ in range(200):
        sim.step(command())
    assert _robot_constraint_rows(sim) == 0
    for _ in range(250):
        state = sim.step(command(grippers={"left": True}, scissors={"right": True}))
    a = sim.data.joint("left_finger_a").qpos[0]
    b = sim.data.joint("left_finger_b").qpos[0]
    assert abs(a - b) < 1e-6 and state.gripper["left"] > 0.99 and state.scissors["right"] > 0.99
    assert _robot_constraint_rows(sim) == 0  # closed: off the far stops too
    for _ in range(1500):  # the bunches fall asleep: the physics has no constraint left
        sim.step(command(grippers={"left": True}, scissors={"right": True}))
    assert sim.data.nefc == 0
    sim.close()
