"""Switching from hand-guiding back to autonomous is bumpless (Section III-C)."""

from __future__ import annotations

import numpy as np

from kinematic_loop import run_loop, tcp_positions
from vendemmia.control import SharedController
from vendemmia.types import ArmMode


def test_switch_back_to_autonomous_after_guiding_10cm_has_no_spike(
    farming_model, farming_description, engine
):
    ctrl = SharedController(farming_model, farming_description, engine=engine)
    q0 = ctrl.kinematics.nominal_posture.copy()
    ctrl.reset(q0)
    dt = ctrl.config.dt
    guide_ticks = 1400  # 2.8 s at 79 mm/s: about 22 cm
    rest_ticks = 1000
    switch_tick = guide_ticks + rest_ticks

    def inputs(k, q):
        h = np.zeros((2, 6))
        if k < guide_ticks:
            h[1, 0] = -20.0  # the operator pulls the right tool along +x with 20 N
        mode = ArmMode.HAND_GUIDING if k < switch_tick else ArmMode.AUTONOMOUS
        return {"wrenches": h, "modes": {"right": mode}}

    qs, _, outs = run_loop(ctrl, q0, switch_tick + 250, inputs)
    right = tcp_positions(ctrl, qs, 1)
    moved = np.linalg.norm(right[switch_tick] - right[0])
    assert moved > 0.10, f"the operator moved the tool {moved:.3f} m"
    speed = np.linalg.norm(np.diff(right, axis=0), axis=1) / dt
    after = speed[switch_tick : switch_tick + 250]
    assert after.max() < 1e-3, f"peak speed after the switch {after.max():.2e} m/s"
    assert outs[-1].modes["right"] is ArmMode.AUTONOMOUS
    hold = ctrl.hold_pose("right")
    np.testing.assert_allclose(hold.position, right[switch_tick + 1], atol=2e-4)
