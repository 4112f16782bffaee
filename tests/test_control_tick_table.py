"""The compiled tick called through its table of buffer addresses."""

from __future__ import annotations

import copy
import inspect
import pickle

import numpy as np
import pytest

from vendemmia.control import SharedController
from vendemmia.control.assembly import assemble_and_check
from vendemmia.control.tick_table import BUFFERS, CERTIFIED_OUT, SCALARS, TickTable, run_tick
from vendemmia.errors import ConfigurationError
from vendemmia.types import ArmMode, EndEffectorTarget

# The arguments of assemble_and_check that are not buffers of the table.
_NOT_BUFFERS = {"model", "data", "head_site", "regularization", "hold_tolerance"}


def test_buffers_follow_the_compiled_ticks_arguments() -> None:
    # run_tick addresses the buffers by their fixed position: it must be their argument order.
    names = [p for p in inspect.signature(assemble_and_check.py_func).parameters
             if p not in _NOT_BUFFERS]
    assert names == [name for name, _, _ in BUFFERS]
    assert SCALARS[:3] == ("model", "data", "head_site")


def _run(ctrl: SharedController, q, **inputs):
    out = ctrl.tick(q, **inputs)
    assert out.ok
    return out


@pytest.mark.parametrize(("measured", "gaze"), [(True, True), (False, False)])
def test_table_tick_equals_the_direct_call(farming_model, farming_description, measured,
                                           gaze) -> None:
    ctrl = SharedController(farming_model, farming_description)
    kin = ctrl.kinematics
    rng = np.random.default_rng(3)
    q = kin.nominal_posture + rng.normal(0.0, 0.1, kin.n)
    ctrl.reset(q)
    target = EndEffectorTarget(ctrl.hold_pose("left").position + 0.03,
                               ctrl.hold_pose("left").orientation)
    for _ in range(3):  # warm active sets: the check settles the tick
        out = _run(ctrl, q, qdot=rng.normal(0.0, 0.1, kin.n) if measured else None,
                   wrenches=rng.normal(0.0, 4.0, (2, 6)), targets={"left": target},
                   modes={"right": ArmMode.HAND_GUIDING},
                   gaze_target=np.array([1.1, 0.2, 1.2]) if gaze else None)
    assert all(level.iterations == 0 for level in out.hqp.levels)
    table = ctrl._table
    assert table is not None
    cells = table.table

    # The state the next call starts from, copied; MuJoCo's data (the kinematics' buffers)
    # is shared: both calls compute it from the same q.
    shared = {"qpos", "site_xpos", "site_xmat", "jacobians"}
    copies = {name: table.buffer(name) if name in shared else table.buffer(name).copy()
              for name, _, _ in BUFFERS}
    # The entries whose length or target changes with the inputs.
    copies["previous_twists"] = (ctrl._measured_twists if measured
                                 else ctrl._previous_twists).copy()
    if not measured:
        copies["qdot"] = np.empty(0)
    if not gaze:
        copies["gaze_target"] = np.empty(0)
    args = []
    for name in inspect.signature(assemble_and_check.py_func).parameters:
        if name in ("model", "data"):
            args.append(int(cells[3 * len(BUFFERS) + SCALARS.index(name)]))
        elif name == "head_site":
            args.append(kin.head_camera_site_id)
        elif name in ("regularization", "hold_tolerance"):
            args.append(getattr(ctrl.solver, name))
        else:
            args.append(copies[name])

    m = run_tick(cells, ctrl.solver.regularization, ctrl.solver.hold_tolerance)
    m_direct, done = assemble_and_check(*args)
    assert (m, cells[CERTIFIED_OUT]) == (m_direct, done) == (int(ctrl._offsets[2]), 2)
    for name in ("rows", "row_targets", "box", "poses", "jacobian", "x_levels", "norms2",
                 "guess", "qdot_command", "twists"):
        np.testing.assert_array_equal(copies[name], table.buffer(name), err_msg=name)


def test_table_follows_the_solvers_buffers(farming_model, farming_description) -> None:
    ctrl = SharedController(farming_model, farming_description)
    fresh = SharedController(farming_model, farming_description)
    q = ctrl.kinematics.nominal_posture + 0.05
    for c in (ctrl, fresh):
        c.reset(q)
    gaze = np.array([1.0, -0.2, 1.3])
    for _ in range(2):
        _run(ctrl, q, gaze_target=gaze)
    first = ctrl._table
    ctrl.solver.reset()  # new check buffers: a new table must point at them
    out = _run(ctrl, q, gaze_target=gaze)
    table = ctrl._table
    assert table is not first
    check = ctrl.solver.check_buffers(2)
    for name in ("box_lower", "box_upper", "guess", "x_levels", "norms2"):
        buffer = table.buffer(name)
        assert buffer is getattr(check, name)
        assert table.table[3 * [b[0] for b in BUFFERS].index(name)] == buffer.ctypes.data
    for _ in range(2):
        expected = _run(fresh, q, gaze_target=gaze)
    np.testing.assert_allclose(out.qdot, expected.qdot, atol=1e-9)


def test_table_rejects_wrong_buffers(farming_model, farming_description) -> None:
    ctrl = SharedController(farming_model, farming_description)
    table = ctrl._table
    assert table is not None
    buffers = {name: table.buffer(name) for name, _, _ in BUFFERS}
    for name, bad in [("q", np.zeros(21, dtype=np.float32)),
                      ("jacobian", np.zeros((21, 12)).T),
                      ("guess", np.zeros(40, dtype=np.int8))]:
        with pytest.raises(ConfigurationError, match=name):
            TickTable({**buffers, name: bad}, farming_model, ctrl.kinematics.data, -1)
    missing = dict(buffers)
    del missing["twists"]
    with pytest.raises(ConfigurationError, match="twists"):
        TickTable(missing, farming_model, ctrl.kinematics.data, -1)
    read_only = buffers["q"].copy()
    read_only.flags.writeable = False
    with pytest.raises(ConfigurationError, match="'q'"):
        TickTable({**buffers, "q": read_only}, farming_model, ctrl.kinematics.data, -1)


def test_table_entries_that_change_per_tick(farming_model, farming_description) -> None:
    ctrl = SharedController(farming_model, farming_description)
    table = ctrl._table
    names = [name for name, _, _ in BUFFERS]
    row = 3 * names.index("previous_twists")
    table.use("previous_twists", 1)
    assert table.table[row] == ctrl._measured_twists.ctypes.data
    table.use("previous_twists", 0)
    assert table.table[row] == ctrl._previous_twists.ctypes.data
    table.set_length("gaze_target", 0)
    assert table.table[3 * names.index("gaze_target") + 1] == 0
    for name, length in [("gaze_target", 4), ("gaze_target", -1), ("rows", 1)]:
        with pytest.raises(ConfigurationError, match=name):
            table.set_length(name, length)


def test_controller_refuses_to_be_copied(farming_model, farming_description) -> None:
    # A copy would keep the original's buffer addresses and write into them.
    ctrl = SharedController(farming_model, farming_description)
    for make in (copy.copy, copy.deepcopy, pickle.dumps):
        with pytest.raises(TypeError, match="SharedController"):
            make(ctrl)
        with pytest.raises(TypeError, match="Kinematics"):
            make(ctrl.kinematics)


def test_table_follows_the_inputs_from_tick_to_tick(farming_model, farming_description):
    ctrl = SharedController(farming_model, farming_description)
    q = ctrl.kinematics.nominal_posture
    ctrl.reset(q)
    names = [name for name, _, _ in BUFFERS]
    gaze = np.array([1.0, 0.1, 1.2])
    for qdot, target in [(np.zeros(21), gaze), (None, gaze), (None, None), (np.zeros(21), None),
                         (np.zeros(21), gaze)]:
        _run(ctrl, q, qdot=qdot, gaze_target=target)
        cells = ctrl._table.table
        assert cells[3 * names.index("qdot") + 1] == (0 if qdot is None else 21)
        assert cells[3 * names.index("gaze_target") + 1] == (0 if target is None else 3)
        previous = ctrl._previous_twists if qdot is None else ctrl._measured_twists
        assert cells[3 * names.index("previous_twists")] == previous.ctypes.data


def test_ticks_holding_their_anchors_follow_a_reset_and_new_targets(farming_model,
                                                                    farming_description):
    # Ticks with no targets and no modes skip the per-arm bookkeeping once every arm holds
    # its packed anchor; a reset (new anchors) or a target must still be followed. A held
    # TCP does not move (the posture works in the null space); one pulled does.
    ctrl = SharedController(farming_model, farming_description)
    kin = ctrl.kinematics
    q0 = kin.nominal_posture.copy()
    ctrl.reset(q0)
    for _ in range(3):
        assert np.abs(ctrl.tick(q0).tcp_twists).max() < 1e-9
    q1 = q0.copy()
    q1[5:12] += 0.08  # the left arm elsewhere
    ctrl.reset(q1)
    # Held at its new pose: no pull back toward the old anchor.
    assert np.abs(ctrl.tick(q1).tcp_twists).max() < 1e-9
    np.testing.assert_array_equal(ctrl._packed_targets[0], ctrl.hold_pose("left").packed)
    hold = ctrl.hold_pose("left")
    target = EndEffectorTarget(hold.position + np.array([0.0, 0.0, 0.02]), hold.orientation)
    moving = ctrl.tick(q1, targets={"left": target})
    assert moving.tcp_twists[0, 2] > 1e-3  # up, toward the target
    for _ in range(2):  # the planner stops: the arm holds the last target, still
        out = ctrl.tick(q1)
    np.testing.assert_allclose(ctrl.hold_pose("left").position, target.position)
    np.testing.assert_array_equal(ctrl._packed_targets[0], ctrl.hold_pose("left").packed)
    assert out.tcp_twists[0, 2] > 1e-3  # still pulled toward it from q1
    assert np.abs(out.tcp_twists[1]).max() < 1e-9  # the right arm holds
