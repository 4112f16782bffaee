"""The compiled kinematics (MuJoCo's C functions called from Numba) against the bindings."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from vendemmia.errors import ConfigurationError
from vendemmia.robot import Kinematics
from vendemmia.robot.compiled_kinematics import forward_into, library_path


def test_compiled_forward_matches_the_python_bindings(farming_model, farming_description):
    compiled = Kinematics(farming_model, farming_description)
    reference = mujoco.MjData(farming_model)
    rng = np.random.default_rng(2)
    lim = compiled.limits
    lo = np.where(np.isfinite(lim.position_lower), lim.position_lower, -2.0)
    hi = np.where(np.isfinite(lim.position_upper), lim.position_upper, 2.0)
    jacp, jacr = np.zeros((3, farming_model.nv)), np.zeros((3, farming_model.nv))
    for _ in range(20):
        q = rng.uniform(lo, hi)
        forward_into(
            compiled.model_address, compiled.data_address, compiled.qpos, q,
            compiled.qpos_index, compiled.jacobian_sites, compiled.jacobians,
        )
        reference.qpos[compiled.qpos_index] = q
        mujoco.mj_kinematics(farming_model, reference)
        mujoco.mj_comPos(farming_model, reference)
        np.testing.assert_array_equal(compiled.data.site_xpos, reference.site_xpos)
        for k, site in enumerate(compiled.jacobian_sites):
            mujoco.mj_jacSite(farming_model, reference, jacp, jacr, int(site))
            np.testing.assert_array_equal(compiled.jacobians[6 * k : 6 * k + 3], jacp)
            np.testing.assert_array_equal(compiled.jacobians[6 * k + 3 : 6 * k + 6], jacr)
    # The head camera's Jacobian follows the TCPs'.
    assert compiled.jacobian_sites[-1] == compiled.head_camera_site_id


def test_the_library_is_found_on_linux_and_macos_and_its_absence_named(tmp_path):
    (tmp_path / f"libmujoco.{mujoco.__version__}.dylib").touch()
    (tmp_path / "libmujoco.so.9.9.9").touch()
    assert library_path(str(tmp_path), "darwin").endswith(f".{mujoco.__version__}.dylib")
    assert library_path(str(tmp_path), "linux").endswith("libmujoco.so.9.9.9")
    with pytest.raises(ConfigurationError, match="no C library"):
        library_path(str(tmp_path), "win32")
    with pytest.raises(ConfigurationError, match="unknown platform"):
        library_path(str(tmp_path), "plan9")
