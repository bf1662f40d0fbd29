import json

import numpy as np
import pytest
import trimesh

from benchbin.grasping import database as dbm
from benchbin.grasping.database import DatabaseConfig, GraspDatabaseError, ObjectGrasps, entry_path, load_or_build
from benchbin.objects import open_object_set
from benchbin.protocol.schema import ObjectsSpec


@pytest.fixture(scope="module")
def prims():
    return open_object_set(ObjectsSpec(set="primitives"))


def test_entry_has_distinct_antipodal_grasps(prims):
    a = prims.asset("cylinder_r15_h60")
    db = load_or_build(a, DatabaseConfig())
    assert 0 < len(db) <= 100
    assert np.allclose(np.linalg.norm(db.axes, axis=1), 1)
    assert (db.robust_epsilon >= 0).all() and (db.robust_epsilon > 0.002).any()
    # distinct: no two grasps both within 4 mm and 15 degrees
    d = np.linalg.norm(db.centers[:, None] - db.centers[None], axis=2)
    par = np.abs(db.axes @ db.axes.T) > np.cos(np.radians(15))
    np.fill_diagonal(d, 1.0)
    assert not ((d < 0.004) & par).any()
    # the stored contacts are antipodal: inside the mu = 0.5 cone
    v = db.contacts[:, 1] - db.contacts[:, 0]
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    assert (np.einsum("ij,ij->i", v, db.normals[:, 0]) >= 1 / np.sqrt(1.25) - 1e-6).all()


def test_cached_by_content_and_config(prims, monkeypatch):
    a = prims.asset("box_30x40x60")
    cfg = DatabaseConfig()
    first = load_or_build(a, cfg)
    assert entry_path(a, cfg).exists()
    monkeypatch.setattr(dbm, "build_object_grasps", lambda *a, **k: pytest.fail("rebuilt a cached entry"))
    again = load_or_build(a, cfg)
    assert np.array_equal(again.centers, first.centers)
    other = DatabaseConfig(friction=0.4)
    assert entry_path(a, other) != entry_path(a, cfg)
    b = prims.asset("box_40x40x40")
    assert entry_path(b, cfg) != entry_path(a, cfg)


def test_deterministic_build(prims):
    a = prims.asset("capsule_r12_h70")
    x = dbm.build_object_grasps(a, DatabaseConfig())
    y = dbm.build_object_grasps(a, DatabaseConfig())
    assert np.array_equal(x.centers, y.centers) and np.array_equal(x.robust_epsilon, y.robust_epsilon)


def test_version_and_shape_checks(prims, tmp_path):
    a = prims.asset("box_30x40x60")
    db = load_or_build(a, DatabaseConfig())
    raw = dict(np.load(entry_path(a, DatabaseConfig())))
    meta = json.loads(bytes(raw["meta"]).decode())
    meta["format"] = 999
    raw["meta"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    np.savez(tmp_path / "old.npz", **raw)
    with pytest.raises(GraspDatabaseError, match="format 999"):
        ObjectGrasps.load(tmp_path / "old.npz")
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(GraspDatabaseError, match="not a grasp database"):
        ObjectGrasps.load(tmp_path / "junk.npz")
    # a corrupt cache entry is rebuilt (with a warning), not trusted
    entry_path(a, DatabaseConfig()).write_bytes(b"corrupt")
    rebuilt = load_or_build(a, DatabaseConfig())
    assert np.array_equal(rebuilt.centers, db.centers)


def test_build_show_cli(cli, tmp_path):
    folder = tmp_path / "meshes"
    folder.mkdir()
    trimesh.creation.box(extents=[30, 40, 50]).export(folder / "mm_box.stl")  # millimetres: fitted
    trimesh.creation.icosphere(radius=1.0).export(folder / "ball.obj")
    code, out, err = cli("grasps", "build", folder, "--workers", "2", "--json")
    assert code == 0, err
    res = json.loads(out)
    assert {r["object"] for r in res["objects"]} == {"meshes/mm_box", "meshes/ball"}
    assert all(0 < r["grasps"] <= 100 for r in res["objects"])
    code, out, err = cli("grasps", "show", folder / "mm_box.stl", "--json")
    assert code == 0 and json.loads(out)["grasps"] > 0
    code, out, err = cli("grasps", "build", "primitivs")
    assert code == 2 and "Did you mean 'primitives'" in err


def test_set_with_no_graspable_object(tmp_path, cli):
    folder = tmp_path / "big"
    folder.mkdir()
    trimesh.creation.box(extents=[0.2, 0.2, 0.2]).export(folder / "crate.stl")  # wider than the jaws
    code, out, err = cli("grasps", "build", folder, "--scale", "1.0")
    assert code == 0 and "no graspable grasp found on: big/crate" in out
