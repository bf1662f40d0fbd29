"""Object folders of URDFs (VGN/GIGA's layout: each X.urdf beside the X_visual.obj and
X_collision.obj it names): a URDF owns its meshes, ``layout: urdf`` refuses a folder that does not
match, visual and collision meshes go where they belong, the URDF's other tags are reported."""

import logging
import math

import numpy as np
import pytest
import trimesh

from benchbin.errors import MeshError, ObjectSetError, ProtocolError
from benchbin.objects import open_object_set
from benchbin.protocol.schema import ObjectsSpec


def _urdf(
    name: str, visual: str, collision: str, mass: float | None = 0.25, contact: bool = True, scale: str = "1 1 1"
) -> str:
    inertial = (
        (
            f'<inertial><origin xyz="0 0 0"/><mass value="{mass}"/>'
            '<inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>'
        )
        if mass
        else ""
    )
    tags = '<contact><lateral_friction value="1.0"/><rolling_friction value="0.0"/></contact>' if contact else ""
    return (
        f'<robot name="{name}"><link name="base_link">{tags}{inertial}'
        f'<visual><geometry><mesh filename="{visual}" scale="{scale}"/></geometry></visual>'
        f'<collision><geometry><mesh filename="{collision}" scale="{scale}"/></geometry></collision>'
        "</link></robot>"
    )


def vgn_folder(root, n: int = 3, **kw):
    """n objects in VGN's layout: the visual mesh a cylinder, the collision mesh a box of other
    extents (so a test can tell which one was used)."""
    root.mkdir(parents=True, exist_ok=True)
    for i in range(n):
        name = f"obj{i}"
        r, h = 0.015 + 0.003 * i, 0.05 + 0.01 * i
        trimesh.creation.cylinder(radius=r, height=h, sections=24).export(str(root / f"{name}_visual.obj"))
        trimesh.creation.box(extents=[2 * r, 2 * r, 1.2 * h]).export(str(root / f"{name}_collision.obj"))
        (root / f"{name}.urdf").write_text(_urdf(name, f"{name}_visual.obj", f"{name}_collision.obj", **kw))
    return root


def spec(path, **kw):
    return ObjectsSpec(path=str(path), scale=1.0, **kw)


def test_urdfs_own_the_meshes_they_name(tmp_path):
    folder = vgn_folder(tmp_path / "test")
    for layout in (None, "urdf"):
        objs = open_object_set(spec(folder, layout=layout))
        assert objs.valid_names() == ["obj0", "obj1", "obj2"]  # 3 objects, not 9
        files = objs.source_files("obj1")
        assert [f.name for f in files] == ["obj1.urdf", "obj1_visual.obj", "obj1_collision.obj"]


def test_loose_mesh_is_an_object_of_its_own_unless_layout_urdf(tmp_path):
    folder = vgn_folder(tmp_path / "f", n=2)
    trimesh.creation.icosphere(radius=0.02).export(str(folder / "ball.obj"))
    assert open_object_set(spec(folder)).valid_names() == ["ball", "obj0", "obj1"]
    with pytest.raises(ObjectSetError, match=r"ball\.obj is a mesh that no URDF names"):
        open_object_set(spec(folder, layout="urdf"))


def test_layout_urdf_refuses_a_urdf_naming_a_missing_mesh(tmp_path):
    folder = vgn_folder(tmp_path / "f", n=2)
    (folder / "obj1_collision.obj").unlink()
    with pytest.raises(ObjectSetError) as err:
        open_object_set(spec(folder, layout="urdf"))
    assert "obj1.urdf names mesh 'obj1_collision.obj', which does not exist" in str(err.value)
    # without the layout the object is skipped with the reason, the rest stay
    assert open_object_set(spec(folder)).valid_names() == ["obj0"]


def test_layout_urdf_refuses_a_folder_without_urdfs(tmp_path):
    (tmp_path / "m").mkdir()
    trimesh.creation.box(extents=[0.03, 0.04, 0.05]).export(str(tmp_path / "m" / "a.obj"))
    with pytest.raises(ObjectSetError, match=r"no \.urdf file in .*[/\\]m \(the layout is X\.urdf"):
        open_object_set(spec(tmp_path / "m", layout="urdf"))


def test_layout_urdf_refuses_an_unreadable_urdf(tmp_path):
    folder = vgn_folder(tmp_path / "f", n=1)
    (folder / "bad.urdf").write_text("<robot><link name='a'>")
    with pytest.raises(ObjectSetError, match=r"bad\.urdf: cannot parse URDF"):
        open_object_set(spec(folder, layout="urdf"))


def test_layout_and_mass_from_need_a_folder():
    with pytest.raises(ValueError, match="'layout' applies to a folder"):
        ObjectsSpec(set="primitives", layout="urdf")
    with pytest.raises(ValueError, match="'mass_from' applies to a folder"):
        ObjectsSpec(set="primitives", mass_from="urdf")


def test_new_fields_are_none_while_unset(tmp_path):
    dumped = ObjectsSpec(path="x").model_dump()
    assert dumped["layout"] is None and dumped["mass_from"] is None
    assert ObjectsSpec(path="x", layout="urdf").model_dump()["layout"] == "urdf"


def test_visual_mesh_for_analysis_collision_mesh_kept_apart(tmp_path):
    folder = vgn_folder(tmp_path / "f", n=1)
    asset = open_object_set(spec(folder, layout="urdf")).asset("obj0")
    assert asset.urdf_path.name == "obj0.urdf" and asset.scale == 1.0
    # the analysis mesh is the visual cylinder (radius 15 mm, 50 mm tall)
    assert np.allclose(np.sort(asset.mesh.extents), [0.03, 0.03, 0.05], atol=1e-6)
    assert len(asset.mesh.vertices) > 8
    # the collision geometry is the box (60 mm tall)
    assert np.allclose(np.sort(asset.urdf_collision.extents), [0.03, 0.03, 0.06], atol=1e-6)


def _rest_height(tmp_path, make_world) -> float:
    """Link-origin height of a VGN-layout object (obj0) set down 5 cm up in ``make_world()`` and settled."""
    folder = vgn_folder(tmp_path / "f", n=1)
    asset = open_object_set(spec(folder, layout="urdf")).asset("obj0")
    world = make_world()
    try:
        world.reset(0.5)
        key = world.add(asset, [0.0, 0.0, 0.05], [0.0, 0.0, 0.0, 1.0])
        world.settle()
        return float(world.pose(key)[2, 3])
    finally:
        world.close()


def test_pybullet_collides_the_collision_mesh(tmp_path):
    """The visual cylinder is 50 mm tall, the collision box 60 mm: standing on the table, the body's
    link origin rests 30 mm up, on the collision mesh."""
    from benchbin.backends.pybullet.config import PybulletConfig
    from benchbin.backends.pybullet.world import World

    assert _rest_height(tmp_path, lambda: World(PybulletConfig())) == pytest.approx(0.030, abs=0.002)


def test_mass_from_density_or_urdf(tmp_path):
    folder = vgn_folder(tmp_path / "f", n=1, mass=0.25)
    dens = open_object_set(spec(folder, layout="urdf")).asset("obj0")
    vol = math.pi * 0.015**2 * 0.05
    assert dens.mass_kg == pytest.approx(max(0.01, 400 * vol), rel=0.02)
    urdf = open_object_set(spec(folder, layout="urdf", mass_from="urdf")).asset("obj0")
    assert urdf.mass_kg == pytest.approx(0.25)


def test_mass_from_urdf_without_mass_is_refused_naming_the_file(tmp_path):
    folder = vgn_folder(tmp_path / "f", n=1, mass=None)
    objs = open_object_set(spec(folder, layout="urdf", mass_from="urdf", names=["obj0"]))
    with pytest.raises(MeshError, match=r"obj0\.urdf: objects\.mass_from is 'urdf' but the URDF has no"):
        objs.valid_names()


def test_what_is_used_and_ignored_is_logged_once_per_set(tmp_path, caplog):
    folder = vgn_folder(tmp_path / "f", n=3)
    with caplog.at_level(logging.WARNING, logger="benchbin.objects"):
        objs = open_object_set(spec(folder, layout="urdf"))
        objs.valid_names()
        objs.asset("obj0")
    notes = [r.getMessage() for r in caplog.records if "URDF objects" in r.getMessage()]
    assert len(notes) == 1
    text = notes[0]
    assert "3 URDF objects" in text and "<collision> meshes for collision" in text
    assert "3 of them give a <mass>, ignored" in text
    assert "<contact> tags lateral_friction, rolling_friction ignored" in text
    assert text.endswith(objs.urdf_notes)


def test_mesh_scale_attribute_is_applied(tmp_path):
    folder = vgn_folder(tmp_path / "f", n=1, scale="2 2 2")
    objs = open_object_set(spec(folder, layout="urdf"))
    asset = objs.asset("obj0")
    assert np.allclose(np.sort(asset.mesh.extents), [0.06, 0.06, 0.10], atol=1e-6)
    assert "<mesh scale> of 1 applied" in objs.urdf_notes


def test_validate_refuses_a_bad_folder_naming_the_file(tmp_path, run_cli=None):
    from benchbin.kinds.check import check_protocol
    from benchbin.protocol.load import load_protocol

    folder = vgn_folder(tmp_path / "objs", n=6)
    trimesh.creation.icosphere(radius=0.02).export(str(folder / "stray.obj"))
    p = tmp_path / "p.yaml"
    p.write_text(
        "benchbin: 2\nname: t\nobjects: {path: objs, scale: 1.0, layout: urdf}\n"
        "conditions: [{name: c, heap: {count: 5}, trials: 1}]\npolicies: [random]\n"
    )
    with pytest.raises(ProtocolError, match=r"objects: .*stray\.obj is a mesh that no URDF names"):
        check_protocol(load_protocol(p), p)
    (folder / "stray.obj").unlink()
    check_protocol(load_protocol(p), p)


def test_scene_scale_draws_scale_the_collision_mesh_and_keep_a_urdf_mass(tmp_path):
    """pile/packed rescale every object (VGN's U(0.8, 1.0) / U(0.7, 0.9)); pybullet's globalScaling,
    which VGN uses, leaves a URDF's <mass> as it is, so mass_from: urdf keeps it too."""
    from benchbin.objects.scaled import scaled_asset

    folder = vgn_folder(tmp_path / "f", n=1, mass=0.25)
    urdf = scaled_asset(open_object_set(spec(folder, layout="urdf", mass_from="urdf")).asset("obj0"), 0.8)
    assert urdf.mass_kg == pytest.approx(0.25) and urdf.urdf_scale == pytest.approx(0.8)
    assert np.allclose(np.sort(urdf.urdf_collision.extents), [0.024, 0.024, 0.048], atol=1e-6)
    dens = open_object_set(spec(folder, layout="urdf")).asset("obj0")
    assert scaled_asset(dens, 0.8).mass_kg == pytest.approx(dens.mass_kg * 0.8**3)


def test_sapien_collides_the_collision_mesh(tmp_path):
    """SAPIEN takes no URDF: it builds the body from the <collision> mesh (the 60 mm box), not the
    50 mm visual cylinder, so the object rests with its link origin 30 mm up as in pybullet."""
    pytest.importorskip("sapien")
    from benchbin.backends.sapien.config import SapienConfig
    from benchbin.backends.sapien.world import World

    assert _rest_height(tmp_path, lambda: World(SapienConfig())) == pytest.approx(0.030, abs=0.002)
