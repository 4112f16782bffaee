"""The rendered frames: bunches of 80–150 berries of 1.2–2.2 cm (from the model's own meshes),
the physics unchanged by the look, a peduncle mostly without depth at ≈ 0.8 m, the robot out of
the head's view at the observation posture, and the look randomised by the seed."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vendemmia.mission.harvest import observation_posture
from vendemmia.robot.farming_robot import BASE_JOINTS, JOINT_NAMES
from vendemmia.world import mjcf
from vendemmia.world.depth_noise import DepthNoiseModel
from vendemmia.world.meshes import unit_icosphere
from vendemmia.world.scenario import generate_scene
from vendemmia.world.simulation import SEG_PEDUNCLE, SEG_ROBOT, VineyardSim, WorldConfig

VERTS_PER_BERRY = len(unit_icosphere(1)[0])


def _berries(model, name: str) -> list[np.ndarray]:
    """Per berry of bunch ``name``, its mesh vertices (in the mesh's frame, m)."""
    out = []
    for m in range(model.nmesh):
        if not model.mesh(m).name.startswith(f"{name}_grapes"):
            continue
        start, count = int(model.mesh_vertadr[m]), int(model.mesh_vertnum[m])
        verts = np.asarray(model.mesh_vert[start:start + count])
        assert count % VERTS_PER_BERRY == 0
        out += list(verts.reshape(-1, VERTS_PER_BERRY, 3))
    return out


@pytest.mark.parametrize(("scenario", "seed"), [("visible", 0), ("multi", 1), ("wrist", 3)])
def test_berry_count_and_size_from_the_model(scenario: str, seed: int) -> None:
    spec = generate_scene(scenario, seed)
    model = mjcf.scene_model(spec)
    counts = []
    for b in spec.bunches:
        berries = _berries(model, b.name)
        counts.append(len(berries))
        assert 80 <= len(berries) <= 150
        for verts in berries:
            r = np.linalg.norm(verts - verts.mean(axis=0), axis=1)
            # Every vertex lies between the equatorial and the polar semi-axis.
            assert 2 * r.min() >= 0.012 - 1e-6 and 2 * r.max() <= 0.022 + 1e-6
        ratio = [np.ptp(np.linalg.norm(v - v.mean(0), axis=1)) for v in berries]
        assert np.mean(ratio) > 5e-4  # slightly ellipsoidal, not spheres
    assert len(counts) == 1 or len(set(counts)) > 1  # the count follows the bunch


def test_the_look_leaves_the_physics_alone() -> None:
    with_look = VineyardSim(WorldConfig.vineyard(), scenario="multi", seed=2)
    plain = VineyardSim(WorldConfig(vineyard_look=False), scenario="multi", seed=2)
    for b in with_look.spec.bunches:
        i, j = with_look.model.body(b.name).id, plain.model.body(b.name).id
        assert with_look.model.body_mass[i] == plain.model.body_mass[j]
        np.testing.assert_array_equal(with_look.model.body_inertia[i], plain.model.body_inertia[j])
        np.testing.assert_array_equal(with_look.model.body_ipos[i], plain.model.body_ipos[j])
    colliding = [g for g in range(with_look.model.ngeom) if with_look.model.geom_contype[g]
                 or with_look.model.geom_conaffinity[g]]
    assert len(colliding) == sum(1 for g in range(plain.model.ngeom)
                                 if plain.model.geom_contype[g] or plain.model.geom_conaffinity[g])
    for name in ("bunch0_grapes0", "bunch0_stalks", "leaf_upper0", "trunk0", "far0"):
        g = with_look.model.geom(name).id
        assert with_look.model.geom_contype[g] == 0 and with_look.model.geom_conaffinity[g] == 0


def _looking_at(sim: VineyardSim, target: np.ndarray, back: float = 0.0) -> np.ndarray:
    """The observation posture with the base ``back`` m behind its start (along −x) and the
    head turned to ``target`` (world, m)."""
    q = observation_posture(np.array(sim.state().q))
    q[JOINT_NAMES.index(BASE_JOINTS[0])] -= back
    lift = q[JOINT_NAMES.index("torso_lift")]
    axis = np.array([0.02 - back, 0.0, 0.33 + 0.09 + lift + 0.8 + 0.08])  # the head's tilt axis
    d = np.asarray(target) - axis
    q[JOINT_NAMES.index("head_pan")] = math.atan2(d[1], d[0])
    q[JOINT_NAMES.index("head_tilt")] = math.atan2(-d[2], math.hypot(d[0], d[1]))
    return q


def test_peduncle_mostly_without_depth_and_robot_out_of_view() -> None:
    valid, robot = [], []
    for seed in (0, 1, 2):
        sim = VineyardSim(WorldConfig.vineyard(), scenario="visible", seed=seed)
        target = sim.spec.bunches[sim.spec.target]
        sim.reset("visible", seed, q0=_looking_at(sim, target.peduncle_center))
        robot.append(float((sim.render_segmentation("head_camera").category == SEG_ROBOT)
                           .mean()))
        # The stem at ≈ 0.8 m: the base 0.15 m farther back than at the start.
        sim.reset("visible", seed, q0=_looking_at(sim, target.peduncle_center, 0.15))
        frame = sim.render("head_camera")
        seg = sim.render_segmentation("head_camera")
        mask = seg.mask(SEG_PEDUNCLE, target.index)
        distance = np.linalg.norm(target.peduncle_center - frame.camera_to_world[:3, 3])
        assert 0.7 < distance < 0.9 and mask.sum() > 100
        clean = sim.render("head_camera", noise=False).depth
        assert (clean[mask] > 0).mean() > 0.99  # the stem is there: the camera loses it
        valid.append(float((frame.depth[mask] > 0).mean()))
        sim.close()
    assert np.mean(valid) < 0.4 and max(valid) < 0.5
    assert max(robot) < 0.1


def test_thin_stems_correlated_noise_and_highlights() -> None:
    model = DepthNoiseModel.stereo()
    fx = 617.0  # the head camera's, at 640×480
    z = np.full((240, 320), 2.0, dtype=np.float32)
    z[40:200, 150:156] = 0.8  # a 7.8 mm stem at 0.8 m: 6 image px, 4 imager px
    z[40:200, 20:120] = 0.8  # a wide surface
    out = model.apply(z, np.random.default_rng(0), fx=fx)
    stem = out[40:200, 151:155]
    assert (stem > 0).mean() < 0.4
    assert (out[50:190, 30:110] > 0).mean() > 0.95
    # Spatially correlated: neighbouring errors on a flat surface agree.
    flat = model.apply(np.full((240, 320), 1.0, dtype=np.float32), np.random.default_rng(1))
    e = flat - 1.0
    ok = (flat[:, :-1] > 0) & (flat[:, 1:] > 0)
    rho = np.corrcoef(e[:, :-1][ok], e[:, 1:][ok])[0, 1]
    assert rho > 0.4
    shiny = np.zeros((240, 320), dtype=bool)
    shiny[60:100, 40:80] = True
    spots = model.apply(z, np.random.default_rng(2), fx=fx, specular=shiny)
    assert (spots[60:100, 40:80] == 0).mean() > 0.6


def test_the_look_varies_with_the_seed() -> None:
    looks = [generate_scene("visible", s).look for s in range(6)]
    assert all(look is not None for look in looks)
    exposures = np.array([look.exposure for look in looks])
    assert np.ptp(exposures[:, 1]) > 0.05
    assert len({tuple(np.round(look.sky_top, 3)) for look in looks}) == 6
    assert len({len(look.row.leaf_centres) for look in looks}) > 2
    assert len({look.bunches[0].count for look in looks}) > 2
    again = generate_scene("visible", 3).look
    np.testing.assert_array_equal(again.bunches[0].centres, looks[3].bunches[0].centres)


def test_look_and_stereo_settings_are_validated() -> None:
    from vendemmia.errors import InputError

    with pytest.raises(InputError, match="vineyard_look"):
        WorldConfig(vineyard_look="yes")  # type: ignore[arg-type]
    with pytest.raises(InputError, match="shadows"):
        WorldConfig(shadows=1)  # type: ignore[arg-type]
    for name, value in (("thin_smear", 1.5), ("specular_drop", -0.1),
                        ("correlated_share", float("nan")), ("thin_block_px", 0),
                        ("correlation_px", 0)):
        with pytest.raises(InputError, match=name):
            DepthNoiseModel(**{name: value})
    with pytest.raises(InputError, match="fx"):
        DepthNoiseModel.stereo().apply(np.ones((8, 8), np.float32), np.random.default_rng(0),
                                       fx=-1.0)
    with pytest.raises(InputError, match="specular"):
        DepthNoiseModel.stereo().apply(np.ones((8, 8), np.float32), np.random.default_rng(0),
                                       specular=np.zeros((4, 4), bool))


def test_render_frames_writes_pictures(tmp_path) -> None:
    from vendemmia.mission.plan import OBSERVATION_ARM
    from vendemmia.world.frames import write_frames

    paths = write_frames(tmp_path, OBSERVATION_ARM, [("visible", 0)], 160, 120)
    assert [p.name for p in paths] == ["visible-0-rgb.png", "visible-0-depth.png"]
    assert all(p.read_bytes().startswith(b"\x89PNG") for p in paths)
