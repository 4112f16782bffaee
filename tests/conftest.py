"""Shared fixtures: the farming robot model and its description are built once per session."""

from __future__ import annotations

import os

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")


@pytest.fixture(scope="session")
def farming_model():
    from vendemmia.robot import farming_robot_model

    return farming_robot_model()


@pytest.fixture(scope="session")
def farming_description():
    from vendemmia.robot import farming_robot_description

    return farming_robot_description()


@pytest.fixture(params=["compiled", "reference"])
def engine(request) -> str:
    """The tick engine a behaviour test runs on: each such test runs on both."""
    return request.param
