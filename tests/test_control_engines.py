"""The two tick engines: the compiled one computes what the reference one computes."""

from __future__ import annotations

import copy
import pickle
import warnings

import numpy as np
import pytest

from vendemmia.control import SharedController
from vendemmia.control import controller as controller_module
from vendemmia.errors import ConfigurationError, InputError
from vendemmia.geometry import matrix_to_quat, rotation_exp
from vendemmia.types import ArmMode, EndEffectorTarget


def _random_inputs(rng: np.random.Generator, ctrl: SharedController, k: int,
                   state: dict) -> dict:
    """One tick's random inputs: a far, fast target for each arm every 100 ticks (joints at
    their limits: ticks the active-set check leaves to the DAQP cascade), modes that switch
    with them, wrenches, a measured q̇ or not, a gaze point or not."""
    if k % 100 == 0:
        state["targets"] = {arm: EndEffectorTarget(
            rng.uniform([-0.5, -1.2, 0.2], [1.8, 1.2, 2.6]),
            matrix_to_quat(rotation_exp(rng.normal(size=3) * 2.0)),
            linear_velocity=rng.normal(size=3) * 2.0, angular_velocity=rng.normal(size=3),
            linear_acceleration=rng.normal(size=3) * 10.0) for arm in ctrl.arm_names}
        state["modes"] = {arm: ArmMode.HAND_GUIDING if rng.random() < 0.3
                          else ArmMode.AUTONOMOUS for arm in ctrl.arm_names}
    inputs: dict = {"wrenches": rng.normal(0.0, 20.0, (2, 6)), "targets": state["targets"],
                    "modes": state["modes"]}
    if rng.random() < 0.5:
        inputs["qdot"] = rng.normal(0.0, 0.1, ctrl.n)
    if rng.random() < 0.5:
        inputs["gaze_target"] = rng.uniform([0.0, -1.0, 0.5], [2.0, 1.0, 2.5])
    return inputs


def test_compiled_and_reference_engines_agree_on_random_ticks(farming_model,
                                                              farming_description):
    compiled = SharedController(farming_model, farming_description)
    reference = SharedController(farming_model, farming_description, engine="reference")
    assert (compiled.engine_name, reference.engine_name) == ("compiled", "reference")
    rng = np.random.default_rng(13)
    q = compiled.kinematics.nominal_posture + rng.normal(0.0, 0.1, compiled.n)
    for ctrl in (compiled, reference):
        ctrl.reset(q)
    worst = 0.0
    solved_by_daqp = 0
    state: dict = {}
    for k in range(600):
        inputs = _random_inputs(rng, compiled, k, state)
        fast, slow = compiled.tick(q, **inputs), reference.tick(q, **inputs)
        assert fast.status == slow.status and fast.reason == slow.reason
        for a, b in [(fast.qdot, slow.qdot), (fast.tcp_twists, slow.tcp_twists),
                     (fast.tcp_pose_array, slow.tcp_pose_array)]:
            worst = max(worst, float(np.abs(a - b).max()))
        assert fast.box_relaxation == pytest.approx(slow.box_relaxation, abs=1e-12)
        assert [r.status for r in fast.hqp.levels] == [r.status for r in slow.hqp.levels]
        solved_by_daqp += any(r.iterations for r in fast.hqp.levels)
        q = q + compiled.config.dt * fast.qdot
    assert worst < 1e-9
    assert 20 < solved_by_daqp < 580  # both solver paths


@pytest.mark.parametrize("field", ["q", "wrenches", "qdot", "gaze_target"])
def test_both_engines_name_a_bad_reading(farming_model, farming_description, engine, field):
    ctrl = SharedController(farming_model, farming_description, engine=engine)
    q = ctrl.kinematics.nominal_posture.copy()
    ctrl.reset(q)
    inputs = {"q": q.copy(), "wrenches": np.zeros((2, 6)), "qdot": np.zeros(ctrl.n),
              "gaze_target": np.array([1.0, 0.0, 1.2])}
    inputs[field] = inputs[field].copy()
    inputs[field].flat[0] = np.inf
    out = ctrl.tick(**inputs)
    assert out.status.name == "INPUT_REJECTED"
    assert out.reason.startswith(field)
    assert not out.qdot.any()
    assert ctrl.last_problem is None
    with pytest.raises(InputError, match=field):
        ctrl.tick(**inputs, strict=True)
    assert ctrl.tick(q).ok


def test_an_unknown_engine_is_refused(farming_model, farming_description):
    with pytest.raises(InputError, match="engine"):
        SharedController(farming_model, farming_description, engine="fast")


def test_without_the_compiled_kinematics_the_reference_engine_runs(
        farming_model, farming_description, monkeypatch):
    monkeypatch.setattr(controller_module, "_load_compiled_engine",
                        lambda: (_ for _ in ()).throw(ConfigurationError("no libmujoco")))
    with pytest.warns(RuntimeWarning, match="reference engine"):
        ctrl = SharedController(farming_model, farming_description)
    assert ctrl.engine_name == "reference"
    ctrl.reset(ctrl.kinematics.nominal_posture)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert ctrl.tick(ctrl.kinematics.nominal_posture).ok


def test_controller_refuses_to_be_copied(farming_model, farming_description, engine):
    # The compiled engine's table holds its buffers' addresses: a copy would write into them.
    ctrl = SharedController(farming_model, farming_description, engine=engine)
    for make in (copy.copy, copy.deepcopy, pickle.dumps):
        with pytest.raises(TypeError, match="SharedController"):
            make(ctrl)


def test_after_a_solver_reset_the_command_is_that_of_a_fresh_controller(
        farming_model, farming_description, engine):
    ctrl = SharedController(farming_model, farming_description, engine=engine)
    fresh = SharedController(farming_model, farming_description, engine=engine)
    q = ctrl.kinematics.nominal_posture + 0.05
    for c in (ctrl, fresh):
        c.reset(q)
    gaze = np.array([1.0, -0.2, 1.3])
    for _ in range(2):
        ctrl.tick(q, gaze_target=gaze)
    ctrl.solver.reset()  # new check buffers, no guess: the cascade solves the next tick
    ctrl.reset(q)
    out = ctrl.tick(q, gaze_target=gaze)
    assert out.ok and any(r.iterations for r in out.hqp.levels)
    expected = fresh.tick(q, gaze_target=gaze)  # settled by the check, exact
    np.testing.assert_allclose(out.qdot, expected.qdot, atol=1e-7)  # (DAQP's ±δ bands)
    for _ in range(2):  # the check settles the next ticks again, on the new buffers
        out, expected = ctrl.tick(q, gaze_target=gaze), fresh.tick(q, gaze_target=gaze)
        assert not any(r.iterations for r in out.hqp.levels)
        np.testing.assert_allclose(out.qdot, expected.qdot, atol=1e-7)


def test_ticks_follow_a_reset_and_new_targets(farming_model, farming_description, engine):
    # A held TCP does not move (the posture works in the null space); after a reset it holds
    # its new pose; one given a target is pulled toward it, and when the planner stops the
    # arm holds that target.
    ctrl = SharedController(farming_model, farming_description, engine=engine)
    q0 = ctrl.kinematics.nominal_posture.copy()
    ctrl.reset(q0)
    for _ in range(3):
        assert np.abs(ctrl.tick(q0).tcp_twists).max() < 1e-9
    q1 = q0.copy()
    q1[5:12] += 0.08  # the left arm elsewhere
    ctrl.reset(q1)
    assert np.abs(ctrl.tick(q1).tcp_twists).max() < 1e-9
    hold = ctrl.hold_pose("left")
    target = EndEffectorTarget(hold.position + np.array([0.0, 0.0, 0.02]), hold.orientation)
    assert ctrl.tick(q1, targets={"left": target}).tcp_twists[0, 2] > 1e-3
    for _ in range(2):
        out = ctrl.tick(q1)
    np.testing.assert_allclose(ctrl.hold_pose("left").position, target.position)
    assert out.tcp_twists[0, 2] > 1e-3  # still pulled toward it from q1
    assert np.abs(out.tcp_twists[1]).max() < 1e-9  # the right arm holds
