"""Bad input: errors that name the field at the API, a safe stop inside the tick."""

from __future__ import annotations

import numpy as np
import pytest

from vendemmia.control import ControllerConfig, ControlStatus, SharedController
from vendemmia.errors import InputError
from vendemmia.tasks.admittance import AdmittanceGains
from vendemmia.types import ArmMode, EndEffectorTarget


@pytest.fixture()
def controller(farming_model, farming_description, engine):
    ctrl = SharedController(farming_model, farming_description, engine=engine)
    ctrl.reset(ctrl.kinematics.nominal_posture)
    return ctrl


@pytest.mark.parametrize(
    ("field", "kwargs"),
    [
        ("q", {"q": np.full(21, np.nan)}),
        ("q", {"q": np.zeros(20)}),
        ("qdot", {"qdot": np.r_[np.zeros(20), np.inf]}),
        ("wrenches", {"wrenches": np.full((2, 6), np.nan)}),
        ("wrenches", {"wrenches": np.zeros(6)}),
        ("gaze_target", {"gaze_target": [np.nan, 0, 1]}),
        ("q", {"q": 0.0}),  # a scalar is not a configuration (no broadcasting)
        ("q", {"q": np.zeros((1, 21))}),
        ("q", {"q": np.array(["a"] * 21)}),
        ("wrenches", {"wrenches": np.full((2, 6), 1j)}),
    ],
)
def test_bad_reading_gives_zero_velocity_and_a_reason(controller, field, kwargs):
    kwargs = dict(kwargs)  # (the parameters are shared by both engines' runs)
    q = kwargs.pop("q", controller.kinematics.nominal_posture)
    out = controller.tick(q, **kwargs)
    assert out.status is ControlStatus.INPUT_REJECTED
    assert out.reason.startswith(field)
    assert np.array_equal(out.qdot, np.zeros(21))
    with pytest.raises(InputError) as excinfo:
        controller.tick(q, **kwargs, strict=True)
    assert excinfo.value.field == field
    # The next good tick works again.
    assert controller.tick(controller.kinematics.nominal_posture).ok


def test_readings_of_other_numeric_kinds_are_read_as_numbers(controller):
    q = controller.kinematics.nominal_posture
    expected = controller.tick(q, wrenches=np.ones((2, 6)), gaze_target=[1.0, 0.2, 1.3])
    for reading in (q.tolist(), q.astype(object), q[::-1].copy()[::-1]):
        controller.reset(q)  # each tick from the same state
        out = controller.tick(reading, wrenches=np.ones((2, 6), dtype=int),
                              gaze_target=np.array([1.0, 0.2, 1.3], dtype=object))
        assert out.ok
        np.testing.assert_allclose(out.qdot, expected.qdot, atol=1e-9)


@pytest.mark.parametrize(
    ("field", "kwargs"),
    [
        ("target.position", {"position": [np.nan, 0, 0], "orientation": [1, 0, 0, 0]}),
        ("target.position", {"position": [0, 0], "orientation": [1, 0, 0, 0]}),
        ("target.orientation", {"position": [0, 0, 0], "orientation": [0, 0, 0, 0]}),
        ("target.orientation", {"position": [0, 0, 0], "orientation": [1, 0, np.inf, 0]}),
        (
            "target.linear_velocity",
            {"position": [0, 0, 0], "orientation": [1, 0, 0, 0], "linear_velocity": [1, 2]},
        ),
    ],
)
def test_bad_target_raises_naming_the_field(field, kwargs):
    with pytest.raises(InputError) as excinfo:
        EndEffectorTarget(**kwargs)
    assert excinfo.value.field == field


def test_unknown_arm_and_bad_mode(controller):
    q = controller.kinematics.nominal_posture
    with pytest.raises(InputError, match="modes"):
        controller.tick(q, modes={"middle": ArmMode.AUTONOMOUS})
    with pytest.raises(InputError, match="modes"):
        controller.tick(q, modes={"left": "autonomous"})
    with pytest.raises(InputError, match="targets"):
        controller.tick(q, targets={"left": (0, 0, 1)})
    with pytest.raises(InputError, match="q"):
        controller.reset(np.zeros(3))


def test_configuration_is_validated():
    with pytest.raises(InputError, match="cbf_gain") as excinfo:
        ControllerConfig(cbf_gain=600.0)
    assert excinfo.value.field == "cbf_gain"
    with pytest.raises(InputError, match="dt") as excinfo:
        ControllerConfig(dt=0.0)
    assert excinfo.value.field == "dt"


def test_inputs_once_let_through_are_named(controller):
    """The inputs that once raised another exception or were accepted wrongly."""
    q = controller.kinematics.nominal_posture
    target = EndEffectorTarget.hold([0.6, 0.2, 1.0], [1, 0, 0, 0])
    for kwargs, field in (({"targets": [target]}, "targets"),
                          ({"targets": (("left", target),)}, "targets"),
                          ({"modes": [ArmMode.AUTONOMOUS]}, "modes"),
                          ({"modes": "autonomous"}, "modes")):
        with pytest.raises(InputError) as excinfo:
            controller.tick(q, **kwargs)
        assert excinfo.value.field == field
    for kwargs, field in (({"q": q > 0}, "q"), ({"qdot": np.zeros(21, bool)}, "qdot"),
                          ({"wrenches": np.full((2, 6), 1e154)}, "wrenches"),
                          ({"qdot": np.full(21, 1e154)}, "qdot"),
                          ({"gaze_target": np.array([True, False, True])}, "gaze_target"),
                          ({"q": [10**400] * 21}, "q")):
        kwargs.setdefault("q", q)
        out = controller.tick(**kwargs)
        assert out.status is ControlStatus.INPUT_REJECTED and out.reason.startswith(field)
        assert np.array_equal(out.qdot, np.zeros(21))
    for kwargs, field in (({"dt": "0.002"}, "dt"), ({"dt": None}, "dt"), ({"dt": [0.002]}, "dt"),
                          ({"dt": 0.002 + 0j}, "dt"), ({"cbf_gain": None}, "cbf_gain"),
                          ({"gains": "abc"}, "gains"), ({"gains": None}, "gains"),
                          ({"gaze_weight": np.inf}, "gaze_weight"),
                          ({"posture_gain": np.inf}, "posture_gain"),
                          ({"gaze_gain": np.inf}, "gaze_gain")):
        with pytest.raises(InputError) as excinfo:
            ControllerConfig(**kwargs)
        assert excinfo.value.field == field
    for call, field in ((lambda: EndEffectorTarget.hold([0, 0, 1], "x"), "target.orientation"),
                        (lambda: EndEffectorTarget([0, 0, 1], [1e300] * 4), "target.orientation"),
                        (lambda: EndEffectorTarget([1j, 0, 1], [1, 0, 0, 0]), "target.position"),
                        (lambda: EndEffectorTarget([1e154, 0, 1], [1, 0, 0, 0]),
                         "target.position"),
                        (lambda: AdmittanceGains.uniform("ab", (1, 1), (1, 1)), "gains.mass")):
        with pytest.raises(InputError) as excinfo:
            call()
        assert excinfo.value.field == field
