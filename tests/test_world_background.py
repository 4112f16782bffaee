"""The painted sky and ground against MuJoCo's own rendering of the sky box and ground plane."""

from __future__ import annotations

import cv2
import mujoco
import numpy as np
import pytest

from vendemmia.errors import ConfigurationError
from vendemmia.world.background import PaintedGround, SkyGradient
from vendemmia.world.cameras import CameraRenderer
from vendemmia.world.simulation import VineyardSim, WorldConfig

W, H = 160, 120


@pytest.fixture(scope="module", params=[("multi", 0), ("visible", 3)])
def scene(request):
    scenario, seed = request.param
    # The schematic look: the look's exposure and its next row (which hides most of the sky)
    # would stand between the two renderings; the painting itself is the same.
    sim = VineyardSim(WorldConfig(vineyard_look=False), scenario=scenario, seed=seed)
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


_SMALL_SCENE = """<mujoco><asset>
  <texture name="t" type="2d" file="{texture}"/>
  <material name="m" texture="t" texrepeat="2 3"/></asset>
  <visual><global offwidth="160" offheight="120"/>
          <quality offsamples="0"/><headlight diffuse="0.3 0.3 0.3"/></visual>
  <worldbody>
    <body euler="0.7 -0.5 0.4">
      <light name="sun" directional="true" dir="0 0 -1" diffuse="0.4 0.4 0.4"
             specular="0.4 0.4 0.4"/>
    </body>
    <light name="under" directional="true" dir="0.95 0 0.3" diffuse="0.3 0.3 0.3"
           specular="0.6 0.6 0.6"/>
    <geom name="floor" type="plane" size="1 1.5 0.25" material="m"/>
    <geom name="buried" type="box" pos="0.3 -0.2 0" size="0.1 0.1 0.1" rgba="1 1 1 1"/>
    <geom name="sunk" type="sphere" pos="-0.5 0.6 0" size="0.15" rgba="1 0 1 1"/>
    <camera name="above" pos="0.1 -0.3 2.2" xyaxes="1 0.2 0 -0.2 0.9 0.3" fovy="90"/>
    <camera name="low" pos="-0.5 -0.9 0.5" xyaxes="1 0 0 0 0.5 0.87" fovy="70"/>
    <camera name="below" pos="0 0 -1" xyaxes="1 0 0 0 -1 0" fovy="60"/>
  </worldbody></mujoco>"""


@pytest.fixture()
def small_scene(tmp_path):
    # A texture of four colours, one corner marked: any flip or shift of it shows.
    texels = np.zeros((64, 64, 3), np.uint8)
    texels[:32, :32] = (220, 40, 40)
    texels[:32, 32:] = (40, 220, 40)
    texels[32:, :32] = (40, 40, 220)
    texels[32:, 32:] = (230, 230, 40)
    texels[:12, :12] = (0, 0, 0)
    path = tmp_path / "quadrants.png"
    cv2.imwrite(str(path), cv2.cvtColor(texels, cv2.COLOR_RGB2BGR))
    model = mujoco.MjModel.from_xml_string(_SMALL_SCENE.format(texture=path))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model, data


def test_painted_ground_on_a_small_scene(small_scene) -> None:
    # An asymmetric texture with different repeats in u and v, a light on a turned body with
    # a specular part, a box half under the ground, the plane's edge in view.
    model, data = small_scene
    sky = ((0.4, 0.6, 0.9), (0.8, 0.8, 0.8))
    painted = CameraRenderer(model, sky=sky, ground="floor")
    rendered = CameraRenderer(model, sky=sky)
    try:
        rgb, depth = painted.render_rgbd(data, "above", 160, 120)
        ref_rgb, ref_depth = rendered.render_rgbd(data, "above", 160, 120)
        geom = rendered.render_segmentation(data, "above", 160, 120)
        floor = geom == 0
        assert 0.2 * floor.size < floor.sum() < 0.9 * floor.size  # the edge is in view
        # Away from the plane's border (MuJoCo draws it as a grid) and the texture's colour
        # edges (MuJoCo filters the texture), the colours and depths agree.
        inner = cv2.erode(floor.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
        assert np.all(depth[inner] > 0)
        np.testing.assert_allclose(depth[inner], ref_depth[inner], atol=1e-4)
        edges = cv2.morphologyEx(ref_rgb, cv2.MORPH_GRADIENT, np.ones((3, 3), np.uint8))
        flat = inner & (edges.max(axis=2) < 30)
        assert flat.sum() > 0.5 * inner.sum()
        error = np.abs(rgb.astype(int) - ref_rgb.astype(int)).max(axis=2)[flat]
        # (MuJoCo interpolates the specular highlight between grid vertices: a few levels.)
        assert np.median(error) <= 3 and error.max() <= 15
        # The buried half of the box stays hidden: the same box pixels, at the same depths.
        box = geom == 1
        assert box.sum() > 10
        np.testing.assert_array_equal(rgb[box], ref_rgb[box])
        np.testing.assert_array_equal(depth[box], ref_depth[box])
        # Seen from low down, the sphere half sunk in the ground shows only its upper half:
        # where MuJoCo shows the ground in front of the lower half, so does the painting.
        _, depth_low = painted.render_rgbd(data, "low", 160, 120)
        _, ref_depth_low = rendered.render_rgbd(data, "low", 160, 120)
        seen_low = rendered.render_segmentation(data, "low", 160, 120)
        sunk = seen_low == 2
        ground_low = cv2.erode((seen_low == 0).astype(np.uint8),
                               np.ones((3, 3), np.uint8)).astype(bool)
        # (ground pixels right under the sphere: its buried half is behind them)
        under = ground_low & cv2.dilate(sunk.astype(np.uint8), np.ones((9, 9), np.uint8),
                                        iterations=2).astype(bool)
        assert sunk.sum() > 20 and under.sum() > 20
        np.testing.assert_array_equal(depth_low[sunk], ref_depth_low[sunk])
        np.testing.assert_allclose(depth_low[ground_low], ref_depth_low[ground_low], atol=1e-4)
        # Lights switched at run time are followed.
        model.light_active[0] = False
        model.vis.headlight.diffuse[:] = 0.6
        rgb_off, _ = painted.render_rgbd(data, "above", 160, 120)
        ref_off, _ = rendered.render_rgbd(data, "above", 160, 120)
        error = np.abs(rgb_off.astype(int) - ref_off.astype(int)).max(axis=2)[flat]
        assert np.median(error) <= 3 and error.max() <= 15
        assert np.abs(rgb_off.astype(int) - rgb.astype(int))[flat].mean() > 5  # (it changed)
        # Segmentation still draws the ground.
        np.testing.assert_array_equal(painted.render_segmentation(data, "above", 160, 120),
                                      geom)
        # From below the plane is culled: the sky and the box's buried half, as MuJoCo
        # shows them (it tints the box through the plane's back face: colours not compared).
        rgb, depth = painted.render_rgbd(data, "below", 160, 120)
        ref_rgb, ref_depth = rendered.render_rgbd(data, "below", 160, 120)
        assert 0 < (depth > 0).sum() < 0.5 * depth.size
        np.testing.assert_array_equal(depth, ref_depth)
        np.testing.assert_array_equal(rgb[depth == 0], ref_rgb[depth == 0])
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


@pytest.mark.parametrize(("change", "message"), [
    ('rgba="0.2 0.7 0.2 1"', "rgba"),
    ('material="glowing"', "emission"),
    ('material="boxed"', "2-D"),
    ('group="1"', "hidden group"),
])
def test_ground_that_would_be_painted_wrong_is_refused(change, message) -> None:
    xml = f"""<mujoco><asset>
      <texture name="t" type="2d" builtin="checker" width="8" height="8"/>
      <texture name="c" type="cube" builtin="checker" width="8" height="8"/>
      <material name="m" texture="t"/>
      <material name="glowing" texture="t" emission="0.5"/>
      <material name="boxed" texture="c"/></asset><worldbody>
      <light directional="true"/>
      <geom name="floor" type="plane" size="1 1 0.1" material="m" {change}/>
    </worldbody></mujoco>"""
    xml = xml.replace('material="m" material=', "material=")
    model = mujoco.MjModel.from_xml_string(xml)
    with pytest.raises(ConfigurationError, match=message):
        CameraRenderer(model, ground="floor")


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
