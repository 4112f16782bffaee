"""MJCF of a scene's look (:class:`~vendemmia.world.look.SceneLook`) and its in-memory assets.

Names (the segmentation classes follow from them, see ``world/rendering.py``'s ``classify_geoms``):

- ``bunch{i}_grapes{t}``: the berries of bunch ``i``'s colour group ``t``, one mesh each;
  ``bunch{i}_stalks``: its rachis branches and pedicels (one mesh); on the bunch's body, mass
  0 and no contact: the bunch's mass and inertia stay those of its physical berries
  (``bunch{i}_berry{k}``, moved to the never-drawn group 1);
- ``leaf_upper{t}``, ``leaf_lower{t}``: every leaf of colour tone ``t`` (the scene's and the
  extra canopy's), upper and lower faces, on the static ``foliage`` body;
- ``trunk{k}``, ``far{k}``, ``far_post{k}``: trunks and cordon beyond the colliding one, the
  next row's foliage and posts, on static bodies, visual only.

Meshes are few and large (a handful of geoms per bunch instead of one per berry): the
physics' per-geom work (kinematics, the collision pass's bounding boxes) does not grow with
the number of berries and leaves, and the renderer draws a mesh in one call.
"""

from __future__ import annotations

from functools import cache

import numpy as np

from vendemmia.world.bunch_shape import TINTS
from vendemmia.world.canopy import LEAF_TONES, leaf_meshes
from vendemmia.world.look import SceneLook
from vendemmia.world.meshes import msh_bytes
from vendemmia.world.scenario import BunchSpec, SceneSpec
from vendemmia.world.textures import foliage_texture, ground_texture, leaf_texture, png_bytes

GROUND_TILE = 1.5  # m of ground per repetition of its texture
GROUND_HALF_SIZE = 20.0  # m: the drawn ground reaches the horizon's haze (MuJoCo's plane
# collides as an infinite plane whatever its size)
_GROUP_STRUCTURE, _GROUP_LEAF, _GROUP_BUNCH = 0, 3, 4


def _v(x: np.ndarray | tuple[float, ...] | list[float]) -> str:
    return " ".join(f"{float(c):.6g}" for c in x)


def _rgba(rgb: np.ndarray, alpha: float = 1.0) -> str:
    return _v([*np.clip(rgb, 0.0, 1.0), alpha])


@cache
def _leaf_png() -> bytes:
    return png_bytes(leaf_texture(np.random.default_rng(0x1EAF)))


@cache
def _foliage_png() -> bytes:
    return png_bytes(foliage_texture(np.random.default_rng(0xF011)))


def assets(spec: SceneSpec) -> tuple[str, dict[str, bytes], str]:
    """The ``<asset>`` entries of the look (textures, materials, meshes), the files they
    name, as bytes (for ``MjModel.from_xml_string(xml, assets)``), and the leaves' geoms."""
    look = spec.look
    if look is None:
        return "", {}, ""
    files: dict[str, bytes] = {
        "leaf.png": _leaf_png(),
        "foliage.png": _foliage_png(),
        "ground.png": png_bytes(ground_texture(np.random.default_rng(look.ground_seed),
                                               grass=look.grass)),
    }
    lines = [
        '<texture name="leaf" type="2d" file="leaf.png"/>',
        '<texture name="foliage" type="2d" file="foliage.png"/>',
        '<material name="leaf_upper" texture="leaf" specular="0.25" shininess="0.35"/>',
        '<material name="leaf_lower" texture="leaf" specular="0.05" shininess="0.1"/>',
        '<material name="foliage" texture="foliage" texrepeat="3 3" specular="0"/>',
        # The berries' wax bloom: a soft, dim highlight.
        '<material name="berry" specular="0.3" shininess="0.25"/>',
        '<material name="stalk" specular="0.05" shininess="0.1"/>',
    ]
    for b, bl in zip(spec.bunches, look.bunches, strict=True):
        for t in range(TINTS):
            v, f = bl.berry_mesh(t)
            if len(f):
                files[f"{b.name}_grapes{t}.msh"] = msh_bytes(v, f)
                lines.append(f'<mesh name="{b.name}_grapes{t}" file="{b.name}_grapes{t}.msh"/>')
        v, f = bl.stalk_mesh()
        files[f"{b.name}_stalks.msh"] = msh_bytes(v, f)
        lines.append(f'<mesh name="{b.name}_stalks" file="{b.name}_stalks.msh"/>')
    parts = _leaf_parts(spec)
    for name, _, _, (v, f, uv) in parts:
        files[f"{name}.msh"] = msh_bytes(v, f, uv)
        lines.append(f'<mesh name="{name}" file="{name}.msh"/>')
    return "\n    ".join(lines), files, _foliage_xml(parts)


def _leaf_parts(spec: SceneSpec) -> list[tuple[str, str, np.ndarray,
                                                tuple[np.ndarray, np.ndarray, np.ndarray]]]:
    """The leaf meshes of ``spec`` (the scene's leaves, then the look's extra ones): per
    mesh, its name, its material, its RGB and (vertices, faces, texture coordinates)."""
    look = spec.look
    assert look is not None
    leaves = spec.leaves
    row = look.row
    centres = np.concatenate([np.array([leaf.center for leaf in leaves]).reshape(-1, 3),
                              row.leaf_centres])
    quats = np.concatenate([np.array([leaf.quat for leaf in leaves]).reshape(-1, 4),
                            row.leaf_quats])
    radii = np.concatenate([np.array([leaf.radii for leaf in leaves]).reshape(-1, 3),
                            row.leaf_radii])
    colours = np.concatenate([np.array([leaf.color for leaf in leaves]).reshape(-1, 3),
                              row.leaf_colours])
    occluder = np.concatenate([[leaf.role == "occluder" for leaf in leaves],
                               np.zeros(len(row.leaf_centres), dtype=bool)]).astype(bool)
    meshes = leaf_meshes(np.random.default_rng(look.ground_seed + 1), centres, quats, radii,
                         colours, occluder)
    out = []
    for t in range(LEAF_TONES):
        if len(meshes.upper[t][1]):
            out.append((f"leaf_upper{t}", "leaf_upper", meshes.upper_colours[t],
                        meshes.upper[t]))
            out.append((f"leaf_lower{t}", "leaf_lower", meshes.lower_colours[t],
                        meshes.lower[t]))
    return out


def _foliage_xml(parts: list) -> str:
    """The leaves' mesh geoms (on the static body ``foliage``)."""
    return "".join(
        f'<geom name="{name}" type="mesh" mesh="{name}" material="{material}"'
        f' rgba="{_rgba(rgb)}" contype="0" conaffinity="0" group="{_GROUP_LEAF}"/>'
        for name, material, rgb, _ in parts
    )


def bunch_look_xml(b: BunchSpec, look: SceneLook) -> list[str]:
    """The bunch body's visual geoms (children of the bunch's body)."""
    bl = look.bunches[b.index]
    lines = []
    for t in range(TINTS):
        if np.any(bl.tint == t):
            lines.append(
                f'  <geom name="{b.name}_grapes{t}" type="mesh" mesh="{b.name}_grapes{t}"'
                f' material="berry" rgba="{_rgba(bl.tint_colours[t])}" mass="0"'
                f' group="{_GROUP_BUNCH}" contype="0" conaffinity="0"/>'
            )
    lines.append(
        f'  <geom name="{b.name}_stalks" type="mesh" mesh="{b.name}_stalks" material="stalk"'
        f' rgba="{_rgba(bl.stalk_colour)}" mass="0" group="{_GROUP_BUNCH}" contype="0"'
        f' conaffinity="0"/>'
    )
    return lines


def row_xml(spec: SceneSpec) -> list[str]:
    """Static bodies of the trunks, the extended cordon and the next row (visual only)."""
    look = spec.look
    assert look is not None
    row = look.row
    trunks = "".join(
        f'<geom name="trunk{k}" type="capsule" fromto="{_v(a)} {_v(b)}" size="{r:.4f}"'
        f' rgba="{_rgba(row.wood)}" contype="0" conaffinity="0" group="{_GROUP_STRUCTURE}"/>'
        for k, (a, b, r) in enumerate(row.trunks)
    )
    far = "".join(
        f'<geom name="far{k}" type="ellipsoid" pos="{_v(c)}" size="{_v(s)}"'
        f' material="foliage" contype="0" conaffinity="0" group="{_GROUP_STRUCTURE}"/>'
        for k, (c, s) in enumerate(zip(row.far_row, row.far_sizes, strict=True))
    )
    posts = "".join(
        f'<geom name="far_post{k}" type="cylinder" pos="{p[0]:.4f} {p[1]:.4f} 1.0"'
        f' size="0.04 1.0" rgba="0.42 0.32 0.2 1" contype="0" conaffinity="0"'
        f' group="{_GROUP_STRUCTURE}"/>'
        for k, p in enumerate(row.far_posts)
    )
    return [f'<body name="trunks">{trunks}</body>', f'<body name="next_row">{far}{posts}</body>']


def ground_half_size(spec: SceneSpec) -> float:
    """Half the side of the drawn ground plane (m)."""
    return 6.0 if spec.look is None else GROUND_HALF_SIZE


def ground_asset(spec: SceneSpec) -> str:
    """The ground's texture and material: soil and dry grass from the look, else a checker."""
    if spec.look is None:
        g = spec.lighting.ground_color
        return (f'<texture name="ground" type="2d" builtin="checker" rgb1="{_v(g)}"'
                f' rgb2="{_v(g * 0.88)}" width="64" height="64"/>\n'
                '    <material name="ground" texture="ground" texrepeat="24 24"'
                ' reflectance="0"/>')
    repeat = 2.0 * GROUND_HALF_SIZE / GROUND_TILE
    return ('<texture name="ground" type="2d" file="ground.png"/>\n'
            f'    <material name="ground" texture="ground" texrepeat="{repeat:g} {repeat:g}"'
            ' specular="0" reflectance="0"/>')
