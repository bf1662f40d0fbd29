import logging

import numpy as np
import pytest
import trimesh

from benchbin.errors import MeshError, ObjectSetError
from benchbin.objects import open_object_set
from benchbin.objects.mesh import normalise, read_mesh
from benchbin.protocol.schema import ObjectsSpec


def test_random_urdfs_split_is_fixed():
    test = open_object_set(ObjectsSpec(set="random_urdfs", split="test"))
    names = test.candidates()
    assert len(names) == 100 and all(n.endswith("0") for n in names)
    train = open_object_set(ObjectsSpec(set="random_urdfs", split="train")).candidates()
    assert len(train) == 900 and not set(train) & set(names)


def test_random_urdfs_168_has_nan_vertices():
    objs = open_object_set(ObjectsSpec(set="random_urdfs", names=["168"]))
    with pytest.raises(MeshError, match="NaN"):
        objs.valid_names()
    # not named explicitly: skipped with a warning that names it
    objs = open_object_set(ObjectsSpec(set="random_urdfs", split="train", names=None))
    objs.candidates = lambda: ["167", "168", "169"]
    assert objs.valid_names() == ["167", "169"]


def test_unknown_object_name_suggests():
    with pytest.raises(ObjectSetError, match="did you mean"):
        open_object_set(ObjectsSpec(set="primitives", names=["box_30x40x61"])).candidates()


def test_fitted_random_urdf_asset_has_decomposition():
    objs = open_object_set(ObjectsSpec(set="random_urdfs", names=["010"]))
    a = objs.asset("010")
    ext = np.sort(a.mesh.bounding_box_oriented.primitive.extents)
    spec = ObjectsSpec(set="random_urdfs")
    # one of the three fitting rules binds, and none is exceeded
    assert ext[0] <= spec.fit_extent_m * 1.001 and ext[1] <= spec.fit_middle_max_m * 1.001
    assert ext[-1] <= spec.max_extent_m * 1.001
    assert any(
        np.isclose(e, lim, rtol=1e-3)
        for e, lim in [(ext[0], spec.fit_extent_m), (ext[1], spec.fit_middle_max_m), (ext[-1], spec.max_extent_m)]
    )
    assert np.allclose(a.mesh.center_mass, 0, atol=1e-6)
    assert len(a.collision_files) > 1  # concave: several convex parts
    parts = [trimesh.load(str(f), force="mesh") for f in a.collision_files]
    lo = np.min([p.bounds[0] for p in parts], axis=0)
    hi = np.max([p.bounds[1] for p in parts], axis=0)
    assert np.allclose(lo, a.mesh.bounds[0], atol=0.006) and np.allclose(hi, a.mesh.bounds[1], atol=0.006)
    # cached: a second set reuses the same files
    again = open_object_set(ObjectsSpec(set="random_urdfs", names=["010"])).asset("010")
    assert again.collision_files == a.collision_files


def test_folder_of_foreign_meshes(tmp_path, caplog):
    # millimetre units, concave, open (not watertight), plus one broken file
    box = trimesh.creation.box(extents=[30, 60, 90])
    box.export(tmp_path / "mm_box.stl")
    ring = trimesh.creation.torus(major_radius=40, minor_radius=10)
    ring.export(tmp_path / "ring.obj")
    open_cyl = trimesh.creation.cylinder(radius=20, height=50)
    open_cyl.update_faces(np.abs(open_cyl.face_normals[:, 2]) < 0.9)  # no caps
    open_cyl.export(tmp_path / "tube.ply")
    (tmp_path / "junk.obj").write_text("this is not a mesh\nv 1 2\nf 1 2 3\n")
    objs = open_object_set(ObjectsSpec(path=str(tmp_path)))
    with caplog.at_level(logging.WARNING, logger="benchbin.objects"):
        names = objs.valid_names()
    assert names == ["mm_box", "ring", "tube"]
    assert "junk" in caplog.text
    box_asset = objs.asset("mm_box")
    # 30 x 60 x 90 mm: the smallest extent would become 3 cm, but the middle one (then 6 cm) is
    # capped at 4.5 cm so the box lying flat still fits the 5 cm jaws
    spec = ObjectsSpec(path=".")
    assert sorted(box_asset.mesh.extents) == pytest.approx([0.0225, spec.fit_middle_max_m, 0.0675], rel=1e-3)
    uncapped = open_object_set(ObjectsSpec(path=str(tmp_path), fit_middle_max_m=None)).asset("mm_box")
    assert sorted(uncapped.mesh.extents) == pytest.approx([0.03, 0.06, 0.09], rel=1e-3)
    tube = objs.asset("tube")
    assert not tube.mesh.is_watertight and tube.mass_kg > 0 and tube.collision_files


def test_explicit_scale_out_of_range_is_an_error(tmp_path):
    trimesh.creation.box(extents=[30, 80, 120]).export(tmp_path / "mm_box.stl")
    objs = open_object_set(ObjectsSpec(path=str(tmp_path), scale=1.0, names=["mm_box"]))
    with pytest.raises(MeshError, match="wrong units"):
        objs.valid_names()


def test_degenerate_meshes(tmp_path):
    flat = trimesh.Trimesh([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], [[0, 1, 2], [1, 3, 2]])
    with pytest.raises(MeshError, match="zero volume"):
        normalise(flat, "flat", None)
    zero_area = trimesh.Trimesh([[0, 0, 0], [0, 0, 0], [0, 0, 0]], [[0, 1, 2]], process=False)
    with pytest.raises(MeshError, match="zero area"):
        normalise(zero_area, "zero", None)
    with pytest.raises(MeshError, match="file not found"):
        read_mesh(tmp_path / "missing.obj")


def test_missing_folder_is_an_error(tmp_path):
    with pytest.raises(ObjectSetError, match="folder not found"):
        open_object_set(ObjectsSpec(path=str(tmp_path / "nowhere")))


def test_validation_verdicts_are_cached_and_follow_file_changes(tmp_path, monkeypatch, caplog):
    import benchbin.objects.sets as sets

    trimesh.creation.box(extents=[30, 60, 90]).export(tmp_path / "a.stl")
    (tmp_path / "bad.obj").write_text("garbage\n")
    assert open_object_set(ObjectsSpec(path=str(tmp_path))).valid_names() == ["a"]
    calls = []
    monkeypatch.setattr(sets.MeshFolder, "_check", lambda self, name: calls.append(name))
    with caplog.at_level(logging.WARNING, logger="benchbin.objects"):
        assert open_object_set(ObjectsSpec(path=str(tmp_path))).valid_names() == ["a"]
    assert calls == [] and "bad" in caplog.text  # from the cache, still warned about
    trimesh.creation.box(extents=[30, 60, 90]).export(tmp_path / "bad.obj")  # repaired: re-checked
    assert open_object_set(ObjectsSpec(path=str(tmp_path))).valid_names() == ["a", "bad"]
    assert calls == ["bad"]
