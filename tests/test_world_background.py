"""The painted sky and ground against MuJoCo's own rendering of the sky box and ground plane."""

from __future__ import annotations

import cv2
import mujoco
import numpy as np
import pytest

from vendemmia.errors import ConfigurationError
from vendemmia.world.background import PaintedGround, SkyGradient
from vendemmia.world.cameras import CameraRenderer
from vendemmia.world.simulation import VineyardSim

W, H = 160, 120


@pytest.fixture(scope="module", params=[("multi", 0), ("visible", 3)])
def scene(request):
    scenario, seed = request.param
    sim = VineyardSim(scenario=scenario, seed=seed)
    reference = CameraRenderer(sim.model)  # sky box and ground plane rendered by MuJoCo
    yield sim, reference
    reference.close()
    sim.close()


@pytest.mark.parametrize("camera", ["head_camera", "left_wrist_camera"])
def test_painted_background_matches_the_rendered_one(scene, camera) -> None:
    sim, reference = scene
    frame = sim.render(camera, W, H, noise=False)
    rgb, depth = reference.render_rgbd(sim.data, camera, W, H)
    geom = reference.render_segmentation(sim.data, camera, W, H)
    ground = geom == mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_GEOM, "ground")
    sky = geom == -1
    assert ground.sum() > 0.2 * W * H and sky.sum() > 0.05 * W * H  # both are in view
    colour_error = np.abs(frame.rgb.astype(int) - rgb.astype(int))
    # Ground: lighting and texture as MuJoCo's (no specular highlight, no mipmapping).
    assert colour_error[ground].mean() < 2.0
    assert np.percentile(colour_error[ground], 99) <= 8
    # Its depth is the exact ray-plane intersection; MuJoCo's comes from a 24-bit buffer.
    within = ground & (depth < 3.0)
    assert np.median(np.abs(frame.depth - depth)[within]) < 1e-4
    assert np.abs(frame.depth - depth)[within].max() < 2e-3
    # Sky: the fitted gradient.
    assert colour_error[sky].mean() < 1.0 and colour_error[sky].max() <= 2
    assert np.all(frame.depth[sky] == 0.0)
    # Everything else is untouched.
    rest = ~ground & ~sky
    assert np.array_equal(frame.rgb[rest], rgb[rest])
    assert np.array_equal(frame.depth[rest], depth[rest])


def test_ground_is_painted_only_where_the_plane_is_seen_from_above() -> None:
    xml = """<mujoco><asset>
      <texture name="t" type="2d" builtin="checker" rgb1="0.8 0.2 0.2" rgb2="0.2 0.2 0.8"
               width="256" height="256"/>
      <material name="m" texture="t" texrepeat="2 2"/></asset>
      <visual><global offwidth="64" offheight="48"/></visual>
      <worldbody><light directional="true" dir="0 0 -1"/>
        <geom name="floor" type="plane" size="1 1 0.25" material="m"/>
        <camera name="above" pos="0 0 1" xyaxes="1 0 0 0 1 0" fovy="120"/>
        <camera name="below" pos="0 0 -1" xyaxes="1 0 0 0 -1 0" fovy="60"/>
      </worldbody></mujoco>"""
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    painted = CameraRenderer(model, sky=((0.4, 0.6, 0.9), (0.8, 0.8, 0.8)), ground="floor")
    rendered = CameraRenderer(model, sky=((0.4, 0.6, 0.9), (0.8, 0.8, 0.8)))
    try:
        rgb, depth = painted.render_rgbd(data, "above", 64, 48)
        ref_rgb, ref_depth = rendered.render_rgbd(data, "above", 64, 48)
        # The 2 m plane fills the middle of a 120° view from 1 m; its edge lies inside.
        seen = depth > 0
        assert 0 < seen.sum() < depth.size
        # The two agree but for the plane's outermost pixels (MuJoCo draws it as a grid).
        inner = cv2.erode(seen.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
        disagree = seen != (ref_depth > 0)
        assert not np.any(disagree & inner) and disagree.sum() < 0.1 * seen.sum()
        same = ~disagree
        assert np.abs(rgb.astype(int) - ref_rgb.astype(int))[same].mean() < 2.0
        np.testing.assert_allclose(depth[inner], ref_depth[inner], atol=1e-4)
        # From below the plane is culled: nothing but sky.
        _, depth = painted.render_rgbd(data, "below", 64, 48)
        assert np.all(depth == 0.0)
    finally:
        painted.close()
        rendered.close()


def test_ground_configuration_errors() -> None:
    xml = """<mujoco><asset><material name="plain"/></asset><worldbody>
      <light directional="false" pos="0 0 3"/>
      <geom name="box" type="box" size="1 1 1"/>
      <geom name="bare" type="plane" size="1 1 0.1" material="plain"/>
      <geom name="infinite" type="plane" size="0 0 0.1"/>
      <body><geom name="moving" type="plane" size="1 1 0.1"/></body>
    </worldbody></mujoco>"""
    model = mujoco.MjModel.from_xml_string(xml)
    for name, message in [("nothing", "no geom"), ("box", "not a plane"),
                          ("moving", "world body"), ("infinite", "finite"),
                          ("bare", "texture")]:
        with pytest.raises(ConfigurationError, match=message):
            PaintedGround.from_model(model, name)


def test_ground_needs_directional_lights() -> None:
    xml = """<mujoco><asset>
      <texture name="t" type="2d" builtin="checker" width="8" height="8"/>
      <material name="m" texture="t"/></asset><worldbody>
      <light directional="false" pos="0 0 3"/>
      <geom name="floor" type="plane" size="1 1 0.1" material="m"/>
    </worldbody></mujoco>"""
    with pytest.raises(ConfigurationError, match="directional"):
        PaintedGround.from_model(mujoco.MjModel.from_xml_string(xml), "floor")


def test_sky_gradient_from_colours() -> None:
    sky = SkyGradient.from_colors((1.0, 0.5, 0.0), (0.0, 0.5, 2.0))
    # Colours are clipped to [0, 1]; straight up (sin e = 1) is 0.95 of the way to the top.
    np.testing.assert_allclose(sky.base + sky.slope, [0.95 * 255, 127.5, 0.05 * 255])
    np.testing.assert_allclose(sky.base - sky.slope, [0.05 * 255, 127.5, 0.95 * 255])
