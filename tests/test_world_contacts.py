"""Contact detection is off only while it cannot matter: no bunch touched yet."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from vendemmia.geometry import look_at_rotation
from vendemmia.world.reach import tool_pose
from vendemmia.world.scenario import SCENARIO_NAMES
from vendemmia.world.simulation import VineyardSim, command
from vendemmia.world.state import GRASP_OK

CONTACT = int(mujoco.mjtDisableBit.mjDSBL_CONTACT)


def _contacts_on(sim: VineyardSim) -> bool:
    return not sim.model.opt.disableflags & CONTACT


@pytest.mark.parametrize("scenario", SCENARIO_NAMES)
def test_untouched_bunches_touch_nothing(scenario: str) -> None:
    """With contacts forced on, hanging bunches never touch the ground, posts or crate."""
    for seed in range(3):
        sim = VineyardSim(scenario=scenario, seed=seed)
        assert not _contacts_on(sim)
        sim.model.opt.disableflags &= ~CONTACT
        for _ in range(300):  # the bunches settle and fall asleep
            sim.step(command())
            assert sim.data.ncon == 0


def test_contacts_come_on_with_the_first_grasp_and_stay_on() -> None:
    sim = VineyardSim(scenario="visible", seed=3)
    target = sim.ground_truth().target_bunch
    q, err, _ = tool_pose(sim.model, sim.data, sim.state().q, "right", "tcp",
                          target.cut_point + np.array([0.0, 0.0, -0.01]),
                          look_at_rotation([1.0, 0.0, 0.0]))
    assert err < 1e-3
    sim.set_joint_positions(q)
    state = None
    for _ in range(120):
        state = sim.step(command(grippers={"right": True}))
    assert state is not None and GRASP_OK in [e.kind for e in state.events]
    assert _contacts_on(sim)
    for _ in range(50):
        state = sim.step(command())  # released: contacts stay on (it may swing into a post)
    assert state.held["right"] is None and _contacts_on(sim)
    sim.reset("visible", 3)
    assert not _contacts_on(sim)
