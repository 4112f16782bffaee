"""The world's readout: one compiled pass from MjData to the state's numbers."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from vendemmia.errors import SimulationError
from vendemmia.robot.farming_robot import ARMS
from vendemmia.world.simulation import GRIPPER_CLOSED, SCISSORS_CLOSED, VineyardSim, WorldConfig
from vendemmia.world.simulation import command as make_command
from vendemmia.world.state import WristReadings
from vendemmia.world.wrist_sensor import WristSensorConfig, WristSensors

BIAS_F = np.array([0.4, -0.3, 0.2])
BIAS_T = np.array([0.02, 0.0, -0.01])


@pytest.fixture(scope="module")
def sim():
    world = VineyardSim(WorldConfig(wrist_sensor=WristSensorConfig(
        force_bias=BIAS_F, torque_bias=BIAS_T, force_noise=0.2, torque_noise=0.01)))
    world.reset("visible", seed=4)
    yield world
    world.close()


def _expected(sim: VineyardSim, noise_row: np.ndarray) -> dict[str, np.ndarray]:
    """The state's numbers read from MjData by hand."""
    m, d = sim.model, sim.data
    wrenches, poses, tools = [], [], []
    for k, arm in enumerate(ARMS):
        force = d.sensordata[m.sensor(f"{arm}_wrist_force").adr[0]:][:3]
        torque = d.sensordata[m.sensor(f"{arm}_wrist_torque").adr[0]:][:3]
        wrenches.append(np.concatenate([force + BIAS_F, torque + BIAS_T])
                        + noise_row[6 * k:6 * k + 6])
        site = d.site(f"{arm}_ft")
        pose = np.eye(4)
        pose[:3, :3] = site.xmat.reshape(3, 3)
        pose[:3, 3] = site.xpos
        poses.append(pose)
        fingers = min(d.joint(f"{arm}_finger_{f}").qpos[0] for f in "ab")  # the least closed
        tools.append((fingers / GRIPPER_CLOSED,
                      d.joint(f"{arm}_scissors").qpos[0] / SCISSORS_CLOSED))
    return {"q": d.qpos[sim._qadr], "qdot": d.qvel[sim._dadr], "wrenches": np.array(wrenches),
            "poses": np.array(poses), "tools": tools}


def test_state_is_what_mujoco_holds_with_bias_and_noise(sim) -> None:
    sim.reset("visible", seed=4)
    sensors: WristSensors = sim._readout.sensors
    velocities = np.zeros(21)
    velocities[5] = 0.3  # the left arm's first joint moves: q̇ and the poses change
    for step in range(12):
        # (reset read the state once: reading k + 1 is the k-th step's)
        noise_row = sensors.noise[(step + 1) % sensors.NOISE_BLOCK].copy()
        state = sim.step(make_command(velocities, grippers={"left": True}))
        want = _expected(sim, noise_row)
        np.testing.assert_array_equal(state.q, want["q"])
        np.testing.assert_array_equal(state.qdot, want["qdot"])
        np.testing.assert_array_equal(state.wrist.wrenches, want["wrenches"])
        np.testing.assert_array_equal(state.wrist.poses, want["poses"])
        for k, arm in enumerate(ARMS):
            assert state.gripper[arm] == want["tools"][k][0]
            assert state.scissors[arm] == want["tools"][k][1]
    assert abs(state.qdot[5]) > 0.1 and state.gripper["left"] > 0.0
    assert np.abs(noise_row).max() > 0.0


def test_noise_is_drawn_block_after_block(sim) -> None:
    # The readings use the noise stream of the world's generator in blocks of NOISE_BLOCK
    # samples, one sample per reading, a new block when one is used up: reading i carries
    # row i mod n of its block (the noise is what a noise-free twin of the world lacks).
    exact = VineyardSim(WorldConfig(wrist_sensor=WristSensorConfig(
        force_bias=BIAS_F, torque_bias=BIAS_T, noise=False)), scenario="visible", seed=4)
    sim.reset("visible", seed=4)  # (its state is reading 0)
    sensors = sim._readout.sensors
    first = sensors.noise.copy()
    n = sensors.NOISE_BLOCK
    noisy = [sim.step(make_command()).wrist.wrenches for _ in range(n + 3)]
    clean = [exact.step(make_command()).wrist.wrenches for _ in range(n + 3)]
    exact.close()
    assert not np.array_equal(sensors.noise, first)  # refilled
    for i in (1, 2, 100, n - 1, n, n + 2):  # reading i is step i − 1
        block = first if i < n else sensors.noise
        np.testing.assert_allclose((noisy[i - 1] - clean[i - 1]).ravel(), block[i % n],
                                   rtol=0, atol=1e-12)


def test_a_kept_state_never_changes(sim) -> None:
    sim.reset("visible", seed=4)
    state = sim.step(make_command(np.full(21, 0.05)))
    copies = (state.q.copy(), state.qdot.copy(), state.wrist.wrenches.copy())
    for _ in range(5):
        sim.step(make_command(np.full(21, 0.05)))
    np.testing.assert_array_equal(state.q, copies[0])
    np.testing.assert_array_equal(state.qdot, copies[1])
    np.testing.assert_array_equal(state.wrist.wrenches, copies[2])
    with pytest.raises(TypeError):
        state.gripper["left"] = 1.0  # read-only mappings
    with pytest.raises(TypeError):
        state.held["left"] = 3


def test_divergence_is_caught_by_the_readout() -> None:
    world = VineyardSim(scenario="visible", seed=1)
    world.step(make_command())
    world.data.qvel[world._dadr[5]] = np.nan  # MuJoCo counts a bad q̇ at the next step
    with pytest.raises(SimulationError, match="diverged"):
        world.step(make_command())
    world.close()


def test_wrist_readings_are_views_of_the_stacked_arrays() -> None:
    wrenches = np.arange(12.0).reshape(2, 6)
    poses = np.tile(np.eye(4), (2, 1, 1))
    readings = WristReadings(ARMS, wrenches, poses)
    assert list(readings) == list(ARMS) and len(readings) == 2
    right = readings["right"]
    np.testing.assert_array_equal(right.force, [6.0, 7.0, 8.0])
    np.testing.assert_array_equal(right.torque, [9.0, 10.0, 11.0])
    assert np.shares_memory(right.force, wrenches) and right is readings["right"]
    with pytest.raises(KeyError):
        readings["middle"]
    from vendemmia.errors import InputError

    with pytest.raises(InputError, match="wrenches"):
        WristReadings(ARMS, np.zeros((2, 5)), poses)
    with pytest.raises(InputError, match="poses"):
        WristReadings(ARMS, wrenches, np.zeros((2, 3, 3)))


def test_the_readout_describes_the_data_it_reads(sim) -> None:
    # Every buffer the compiled pass reads is the MjData's own array (not a copy), so it
    # follows every step.
    readout = sim._readout
    assert readout.buffer("qpos").ctypes.data == sim.data.qpos.ctypes.data
    assert readout.buffer("sensordata").ctypes.data == sim.data.sensordata.ctypes.data
    assert readout.buffer("noise") is readout.sensors.noise
    first = int(mujoco.mjtWarning.mjWARN_BADQPOS)
    warnings = readout.buffer("warnings")
    assert warnings[2 * first + 1] == sim.data.warning.number[first]
