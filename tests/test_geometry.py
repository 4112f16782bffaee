"""Rotation helpers against SciPy (scalar-last there, scalar-first here)."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from vendemmia.geometry import matrix_to_quat, quat_to_matrix, rotation_exp, rotation_log


def test_log_exp_and_quaternions_match_scipy():
    rng = np.random.default_rng(0)
    for _ in range(500):
        vec = rng.normal(size=3)
        vec *= rng.uniform(0, np.pi - 1e-3) / np.linalg.norm(vec)
        ref = Rotation.from_rotvec(vec)
        np.testing.assert_allclose(rotation_exp(vec), ref.as_matrix(), atol=1e-12)
        np.testing.assert_allclose(rotation_log(ref.as_matrix()), vec, atol=1e-8)
        xyzw = ref.as_quat()
        wxyz = np.r_[xyzw[3], xyzw[:3]]
        wxyz *= np.sign(wxyz[0])
        np.testing.assert_allclose(matrix_to_quat(ref.as_matrix()), wxyz, atol=1e-12)
        np.testing.assert_allclose(quat_to_matrix(wxyz), ref.as_matrix(), atol=1e-12)


def test_log_near_pi_and_zero():
    for axis in np.eye(3):
        vec = axis * (np.pi - 1e-7)
        np.testing.assert_allclose(rotation_log(rotation_exp(vec)), vec, atol=1e-6)
    assert np.allclose(rotation_log(np.eye(3)), 0.0)
