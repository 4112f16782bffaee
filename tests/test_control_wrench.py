"""Wrench processing on real simulated readings: tare, rotation, moment transfer, payload."""

from __future__ import annotations

import numpy as np
import pytest

from vendemmia.control.wrench import WrenchBank, WrenchProcessor, tool_inertia_from_model
from vendemmia.errors import InputError
from vendemmia.robot import farming_robot_model
from vendemmia.world.simulation import VineyardSim, WorldConfig, command
from vendemmia.world.wrist_sensor import WristSensorConfig

ARM = "right"


@pytest.fixture(scope="module")
def sim():
    world = VineyardSim(WorldConfig(wrist_sensor=WristSensorConfig(
        force_bias=np.array([0.4, -0.3, 0.2]), torque_bias=np.array([0.02, 0.0, -0.01]),
        noise=False)))
    world.reset("visible", seed=3)
    yield world
    world.close()


def settle(world, steps=300):
    state = None
    for _ in range(steps):
        state = world.step(command())
    return state


def processed(processor, state, world):
    reading = state.wrist[ARM]
    pose = reading.sensor_to_world
    tcp = world.data.site(f"{ARM}_tcp").xpos.copy()
    return processor.process(reading.force, reading.torque, pose[:3, :3], pose[:3, 3], tcp)


def test_tool_inertia_is_the_gripper():
    tool = tool_inertia_from_model(farming_robot_model(), f"{ARM}_ft")
    assert tool.mass == pytest.approx(0.8)
    assert 0.0 < tool.center_of_mass[0] < 0.16  # between the sensor and the TCP
    with pytest.raises(InputError, match="sensor_site"):
        tool_inertia_from_model(farming_robot_model(), "nope")


def test_known_push_gives_minus_f_ext_at_the_tcp(sim):
    tool = tool_inertia_from_model(farming_robot_model(), f"{ARM}_ft")
    processor = WrenchProcessor(tool, dt=0.002, cutoff_hz=None)
    sim.clear_pushes()
    rest = settle(sim)
    reading = rest.wrist[ARM]
    processor.calibrate_bias(reading.force, reading.torque, reading.sensor_to_world[:3, :3])
    assert np.abs(processed(processor, rest, sim)).max() < 1e-6

    f_ext = np.array([6.0, -4.0, 9.0])
    tcp = sim.data.site(f"{ARM}_tcp").xpos.copy()
    point = tcp + np.array([0.0, 0.0, 0.03])  # 3 cm above the TCP
    sim.push(ARM, f_ext, point)
    state = settle(sim, 600)
    h = processed(processor, state, sim)
    tcp = sim.data.site(f"{ARM}_tcp").xpos.copy()
    expected_moment = -np.cross(point - tcp, f_ext)
    np.testing.assert_allclose(h[:3], -f_ext, rtol=0.02, atol=0.05)
    np.testing.assert_allclose(h[3:], expected_moment, atol=0.02)
    sim.clear_pushes()


def test_low_pass_filter_converges_to_the_step():
    tool = tool_inertia_from_model(farming_robot_model(), f"{ARM}_ft")
    processor = WrenchProcessor(tool, dt=0.002, cutoff_hz=10.0)
    up = np.array([0.0, 0.0, tool.mass * 9.81])
    zero = np.zeros(3)
    out = [processor.process(up + np.array([5.0, 0, 0]), zero, np.eye(3), zero, zero)[0]
           for _ in range(200)]
    processor.reset()
    first = processor.process(up + np.array([5.0, 0, 0]), zero, np.eye(3), zero, zero)[0]
    assert first == pytest.approx(5.0)  # a reset filter starts at the sample
    assert out[-1] == pytest.approx(5.0, abs=1e-3)


def test_payload_tare_removes_a_held_weight_in_any_orientation():
    tool_mass = 0.0
    from vendemmia.control.wrench import ToolInertia
    from vendemmia.geometry import rotation_exp

    processor = WrenchProcessor(ToolInertia(tool_mass, np.zeros(3)), dt=0.002, cutoff_hz=None)
    bunch_mass, arm_s = 0.3, np.array([0.12, 0.0, -0.05])  # its COM in the sensor frame
    weight = np.array([0.0, 0.0, -bunch_mass * 9.81])

    def reading(rotation):
        # The arm holds the bunch up: reading = −(weight) in the sensor frame, torque likewise.
        force_world = -weight
        torque_world = np.cross(rotation @ arm_s, force_world)
        return rotation.T @ force_world, rotation.T @ torque_world

    r0 = np.eye(3)
    processor.tare_payload(*reading(r0), r0)
    assert processor.payload_mass == pytest.approx(bunch_mass)
    for rotvec in ([0.0, 0.0, 0.8], [0.0, 0.3, 0.0], [0.2, -0.1, 0.4]):
        r = rotation_exp(np.array(rotvec))
        h = processor.process(*reading(r), r, np.zeros(3), np.zeros(3))
        assert np.abs(h[:3]).max() < 1e-9
    processor.clear_payload()
    h = processor.process(*reading(r0), r0, np.zeros(3), np.zeros(3))
    assert h[2] == pytest.approx(bunch_mass * 9.81)  # the robot holds the bunch up


def test_process_into_is_process_with_the_sensor_pose(sim):
    # The loop's form (4×4 pose, written into a row of a caller's array) gives the same
    # filtered h as process(), sample after sample, payload tared.
    tool = tool_inertia_from_model(farming_robot_model(), f"{ARM}_ft")
    plain = WrenchProcessor(tool, dt=0.002, cutoff_hz=20.0)
    into = WrenchProcessor(tool, dt=0.002, cutoff_hz=20.0)
    sim.clear_pushes()
    state = settle(sim, 50)
    reading = state.wrist[ARM]
    for p in (plain, into):
        p.calibrate_bias(reading.force, reading.torque, reading.sensor_to_world[:3, :3])
        p.tare_payload(reading.force + np.array([0.0, 0.0, 2.0]), reading.torque,
                       reading.sensor_to_world[:3, :3])
    sim.push(ARM, np.array([3.0, -2.0, 1.0]))
    rows = np.zeros((2, 6))
    for _ in range(20):
        state = sim.step(command())
        reading = state.wrist[ARM]
        tcp = sim.data.site(f"{ARM}_tcp").xpos.copy()
        expected = processed(plain, state, sim)
        into.process_into(reading.force, reading.torque, reading.sensor_to_world, tcp,
                          rows[1])
        np.testing.assert_allclose(rows[1], expected, rtol=0, atol=1e-12)
    assert np.abs(rows[1]).max() > 1.0 and not rows[0].any()
    sim.clear_pushes()


def test_process_into_refuses_what_it_would_misread() -> None:
    processor = WrenchProcessor(tool_inertia_from_model(farming_robot_model(), f"{ARM}_ft"),
                                dt=0.002)
    zero, pose, tcp = np.zeros(3), np.eye(4), np.zeros(3)
    big = np.zeros(12)
    for out in (big[:3], big[::2], np.zeros(6, dtype=np.float32), np.zeros((1, 6))):
        with pytest.raises(InputError, match="out"):
            processor.process_into(zero, zero, pose, tcp, out)
    assert not big.any()
    with pytest.raises(InputError, match="sensor_to_world"):
        processor.process_into(zero, zero, np.eye(3), tcp, np.zeros(6))
    with pytest.raises(InputError, match="force"):
        processor.process_into(np.zeros(2), zero, pose, tcp, np.zeros(6))


def test_bank_is_each_processor_on_its_own_wrist(sim):
    # One compiled call for both wrists gives, sample after sample, what each processor gives
    # alone (its bias, its tared payload and its filter state), bit for bit.
    model = farming_robot_model()
    arms = ("left", "right")
    tools = [tool_inertia_from_model(model, f"{arm}_ft") for arm in arms]
    alone = [WrenchProcessor(tool, dt=0.002, cutoff_hz=25.0) for tool in tools]
    banked = [WrenchProcessor(tool, dt=0.002, cutoff_hz=25.0) for tool in tools]
    bank = WrenchBank(banked)
    sim.clear_pushes()
    state = settle(sim, 50)
    for k, arm in enumerate(arms):
        reading = state.wrist[arm]
        for p in (alone[k], banked[k]):
            p.calibrate_bias(reading.force, reading.torque, reading.sensor_to_world[:3, :3])
    right = state.wrist["right"]
    for p in (alone[1], banked[1]):  # a payload on the right wrist only
        p.tare_payload(right.force + np.array([0.0, 0.0, 2.5]), right.torque,
                       right.sensor_to_world[:3, :3])
    sim.push("left", np.array([-2.0, 4.0, 1.5]))
    sim.push(ARM, np.array([3.0, -2.0, 1.0]))
    out = np.zeros((2, 6))
    for _ in range(20):
        state = sim.step(command())
        tcp = np.array([sim.data.site(f"{arm}_tcp").xpos for arm in arms])
        # The controller's TCP pose rows (position, then rotation) fit as they are.
        tcp_rows = np.hstack([tcp, np.zeros((2, 9))])
        bank.process_into(state.wrist.wrenches, state.wrist.poses, tcp_rows, out)
        for k, arm in enumerate(arms):
            reading = state.wrist[arm]
            pose = reading.sensor_to_world
            expected = alone[k].process(reading.force, reading.torque, pose[:3, :3],
                                        pose[:3, 3], tcp[k])
            np.testing.assert_array_equal(out[k], expected)
    assert np.abs(out).min(axis=1).max() > 0.0 and np.abs(out[:, :3]).max() > 1.0
    sim.clear_pushes()


def test_bank_names_the_array_it_cannot_read() -> None:
    model = farming_robot_model()
    bank = WrenchBank([WrenchProcessor(tool_inertia_from_model(model, f"{arm}_ft"), 0.002)
                       for arm in ("left", "right")])
    readings, poses = np.zeros((2, 6)), np.tile(np.eye(4), (2, 1, 1))
    tcp, out = np.zeros((2, 3)), np.zeros((2, 6))
    bank.process_into(readings, poses, tcp, out)  # the kinds it takes
    cases = {
        "readings": (np.zeros((3, 6)), poses, tcp, out),
        "sensor_poses": (readings, np.zeros((2, 3, 3)), tcp, out),
        "tcp_positions": (readings, poses, np.zeros((2, 2)), out),
        "out": (readings, poses, tcp, np.zeros((2, 6), dtype=np.float32)),
    }
    cases["readings "] = (np.zeros((2, 12))[:, ::2], poses, tcp, out)  # not contiguous
    cases["out "] = (readings, poses, tcp, np.zeros(12))
    for field, args in cases.items():
        with pytest.raises(InputError, match=field.strip()):
            bank.process_into(*args)
    with pytest.raises(InputError, match="processors"):
        WrenchBank([])
