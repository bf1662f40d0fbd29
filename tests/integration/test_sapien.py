"""The SAPIEN backend: what it shares with pybullet, its gripper, its errors, its determinism.
(The conformance suite, tests/integration/test_backend_conformance.py, covers the contract.)"""

import json
import subprocess
import sys
import types

import numpy as np
import pytest
from scipy import ndimage

from benchbin.backends import make_backend
from benchbin.errors import MissingDependencyError
from benchbin.objects import open_object_set
from benchbin.sim.camera import sample_camera
from benchbin.sim.heap import HeapSpec, sample_heap
from benchbin.sim.render import render_depth, table_depth
from benchbin.transforms import invert
from benchbin.types import Grasp3D
from builders import make_protocol, protocol_file
from conftest import ROOT, write

sapien = pytest.importorskip("sapien")

BOX = "box_30x40x60"


# the dynamic sapien cell with a small camera
SMALL = {
    "backend": {"name": "sapien", "execution": "dynamic"},
    "camera": {"width_px": 160, "height_px": 120, "focal_px": [130.0, 132.5]},
}


@pytest.fixture(scope="module")
def prims():
    return open_object_set(make_protocol(SMALL, count=4).objects)


def _single(backend, objs, name=BOX, friction=0.5, seed=0):
    cam = sample_camera(backend.protocol.camera, np.random.default_rng(seed))
    heap = HeapSpec(seed, [name], [np.zeros(2)], [np.array([0, 0, 0, 1.0])], friction, cam)
    return backend.reset(heap, [objs.asset(name)])


def test_missing_sapien_names_the_extra(cli, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "sapien", None)  # import sapien now fails as if not installed
    proto = protocol_file(tmp_path / "p.yaml", name="s", backend={"name": "sapien"}, count=2)
    code, out, err = cli("validate", proto)
    assert code == 2
    assert f"{proto}: backend.name: backend 'sapien' needs SAPIEN 3" in err
    assert "pip install 'benchbin[sapien]'" in err and "(got 'sapien')" in err
    with pytest.raises(MissingDependencyError, match=r"pip install 'benchbin\[sapien\]'"):
        make_backend(make_protocol(SMALL, count=4))
    code, out, err = cli("run", proto, "--out", tmp_path / "run", "--no-progress")
    assert code == 2 and "pip install 'benchbin[sapien]'" in err and not (tmp_path / "run" / "attempts.jsonl").exists()


def test_sapien_2_is_refused(monkeypatch):
    monkeypatch.setitem(sys.modules, "sapien", types.SimpleNamespace(__version__="2.2.2"))
    with pytest.raises(MissingDependencyError, match=r"needs SAPIEN 3.x, found sapien 2.2.2"):
        make_backend(make_protocol(SMALL, count=4))


def test_same_heap_spec_as_pybullet(prims):
    """Objects, friction and camera come from the engine-independent heap spec, not from the engine."""
    p = make_protocol(SMALL, count=4, sim={"workspace_radius_m": 0.5})  # nothing leaves: every drawn object is there
    heap = sample_heap(p, p.conditions[0], prims.valid_names(), 11)
    for name in ("pybullet", "sapien"):
        b = make_backend(make_protocol(SMALL, count=4, backend={"name": name}, sim={"workspace_radius_m": 0.5}))
        obs = b.reset(heap, [prims.asset(n) for n in heap.objects])
        st = b.state()
        assert sorted(o.name for o in st.objects) == sorted(prims.qualified(n) for n in heap.objects)
        assert st.friction == heap.friction
        assert np.array_equal(obs.camera_pose, heap.camera.pose) and obs.intrinsics == heap.camera.intrinsics
        b.close()


def test_observation_is_the_shared_renderer_and_noise_on_the_state(prims):
    """SAPIEN's depth is the Embree image of its own state with the noise model drawn from the heap
    seed's generator, exactly as pybullet's. The noise is rebuilt here from its definition (one
    Gamma factor, then a N(0, sigma) grid every gp_grid_px pixels upsampled bicubically by
    scipy's zoom and added to the pixels > 0, clamped at 0), not with ``apply_noise``."""
    b = make_backend(make_protocol(SMALL, count=4, noise={"gp_prob": 1.0}))  # the field on every image
    heap = sample_heap(b.protocol, b.protocol.conditions[0], prims.valid_names(), 4)
    obs = b.reset(heap, [prims.asset(n) for n in heap.objects])
    cam_T_world = invert(heap.camera.pose)
    meshes = []
    for o in b.state().objects:
        T = cam_T_world @ o.pose
        meshes.append((np.asarray(o.asset.mesh.vertices) @ T[:3, :3].T + T[:3, 3], np.asarray(o.asset.mesh.faces)))
    background = table_depth(heap.camera.intrinsics, heap.camera.pose, 0.0, b.config.table_half_extent_m)
    depth, labels = render_depth(meshes, heap.camera.intrinsics, background)
    spec, rng = b.protocol.noise, np.random.default_rng([heap.seed, 0x0B5E])
    g = rng.gamma(spec.gamma_shape, spec.gamma_scale)
    assert rng.random() < spec.gp_prob
    h, w = depth.shape
    gh, gw = -(-h // spec.gp_grid_px), -(-w // spec.gp_grid_px)
    field = ndimage.zoom(rng.normal(0.0, spec.gp_sigma_m, (gh, gw)), (h / gh, w / gw), order=3, mode="reflect")
    clean = depth.astype(np.float64)
    expected = np.where(clean > 0, np.maximum(clean * g + field, 0.0), 0.0)
    assert obs.depth.dtype == np.float32 and obs.depth.shape == (h, w)
    np.testing.assert_allclose(obs.depth, expected, rtol=0, atol=2e-6)
    assert np.abs(obs.depth - clean * g).max() > 1e-3  # the field is there
    assert np.array_equal(obs.segmask, labels >= 0)
    b.close()


def test_rest_offset_rests_objects_a_skin_apart_and_the_fingers_still_touch(prims):
    """backend.params.rest_offset_m: a box comes to rest twice the offset above the table (its
    shape's and the table's), the fingers' touch test allows for it, and a centre grasp still lifts
    the box; an offset not below contact_offset_m is refused naming both."""
    rests = {}
    for offset in (0.0, 0.0005):
        b = make_backend(make_protocol(SMALL, count=4, backend={"name": "sapien", "params": {"rest_offset_m": offset}}))
        _single(b, prims)
        o = b.state().objects[0]
        low = float((np.asarray(o.asset.mesh.vertices) @ o.pose[:3, :3].T + o.pose[:3, 3])[:, 2].min())
        rests[offset] = low - b.state().table_z
        g = Grasp3D(o.pose[:3, 3].copy(), o.pose[:3, 0].copy(), np.array([0, 0, -1.0]), 0.05)
        assert b.execute(g).success, offset
        b.close()
    assert abs(rests[0.0]) < 2e-4
    assert abs(rests[0.0005] - 0.001) < 3e-4
    with pytest.raises(Exception, match=r"rest_offset_m \(0.005\) must be less than contact_offset_m \(0.004\)"):
        make_backend(make_protocol(SMALL, count=4, backend={"name": "sapien", "params": {"rest_offset_m": 0.005}}))


def test_gripper_has_the_protocol_geometry(prims):
    b = make_backend(make_protocol(SMALL, count=4))
    _single(b, prims)
    spec, g = b.protocol.gripper, b.gripper
    T = Grasp3D(np.array([0.1, -0.05, 0.2]), np.array([0.6, 0.8, 0.0]), np.array([0.0, 0.0, -1.0]), 0.03).frame()
    g.place(T, 0.03)
    assert np.allclose(g.pose(), T, atol=1e-6)
    assert g.gap() == pytest.approx(0.03, abs=1e-6)
    x = 0.03 / 2 + spec.finger_thickness_m / 2
    z = spec.finger_tip_beyond_m - spec.finger_length_m / 2
    for link, i in g.fingers.items():
        centre = T[:3, :3] @ np.array([(-x, x)[i], 0.0, z]) + T[:3, 3]
        assert np.allclose(np.asarray(link.entity.get_pose().p), centre, atol=1e-5)
        # the finger's boxes (its face set back around the pad, finger_pad_m) fill the finger box
        shapes = link.get_collision_shapes()
        lo = np.min([np.asarray(s.local_pose.p) - s.half_size for s in shapes], axis=0)
        hi = np.max([np.asarray(s.local_pose.p) + s.half_size for s in shapes], axis=0)
        assert np.allclose(hi - lo, [spec.finger_thickness_m, spec.finger_breadth_m, spec.finger_length_m], atol=1e-6)
        assert np.allclose((hi + lo) / 2, 0.0, atol=1e-6)
    b.close()


@pytest.mark.parametrize("backend", ["pybullet", "sapien"])
def test_same_failure_rules_as_pybullet(prims, backend):
    b = make_backend(
        make_protocol(SMALL, count=4, backend={"name": backend}, gripper={"force_n": 0.2})
    )  # 2 x 0.2 N x 0.5 < the box's 0.28 N
    _single(b, prims)
    centre = b.state().objects[0].pose[:3, 3]
    down = np.array([0.0, 0.0, -1.0])
    out = b.execute(Grasp3D(centre, np.array([1.0, 0.0, 0.0]), down, 0.05))
    assert out.reason == "slipped" and prims.qualified(BOX) in out.info["touched"] and b.num_objects() == 1
    # a start pose (10 cm back along the approach) with a finger inside the box
    out = b.execute(Grasp3D(centre + np.array([0.035, 0.0, -0.08]), np.array([1.0, 0.0, 0.0]), down, 0.05))
    assert out.reason == "collision" and b.num_objects() == 1
    b.close()


def test_mesh_sapien_cannot_convexify_is_skipped_with_the_reason(prims, tmp_path, caplog):
    import copy

    bad = copy.copy(prims.asset("box_40x40x40"))
    bad._cache = {"collision": [write(tmp_path / "part_00.obj", "# no vertices\n")]}
    b = make_backend(make_protocol(SMALL, count=4))
    cam = sample_camera(b.protocol.camera, np.random.default_rng(0))
    heap = HeapSpec(
        0, [BOX, "box_40x40x40"], [np.zeros(2), np.array([0.06, 0.0])], [np.array([0, 0, 0, 1.0])] * 2, 0.5, cam
    )
    with caplog.at_level("WARNING", logger="benchbin.backends"):
        b.reset(heap, [prims.asset(BOX), bad])
    assert b.object_names() == [prims.qualified(BOX)]
    reason = b.stats["skipped_objects"][prims.qualified("box_40x40x40")]
    assert "SAPIEN cannot make a convex collision shape of part part_00.obj" in reason
    assert "skipping object primitives/box_40x40x40" in caplog.text
    b.close()


def _run_protocol(path, execution, policies, trials):
    """A short run in SAPIEN at a small camera: heaps of three, ``trials`` trials of ``policies``."""
    return protocol_file(
        path,
        name=f"sapien-{execution}",
        seed=4,
        backend={"name": "sapien", "execution": execution},
        camera={"width_px": 320, "height_px": 240, "focal_px": [260, 265]},
        conditions=[{"name": "h3", "heap": {"count": 3}, "trials": trials}],
        stop={"consecutive_failures": 2, "max_attempts": 3},
        policies=policies,
    )


def _attempts(run_dir):
    rows = [json.loads(x) for x in (run_dir / "attempts.jsonl").read_text().splitlines() if x.strip()]
    keep = ("run_key", "attempt", "q", "success", "reason", "n_lifted", "objects_before", "objects_after", "info")
    out = [
        {**{k: r[k] for k in keep}, "plan": {k: v for k, v in (r["plan"] or {}).items() if k != "plan_time_s"}}
        for r in rows
    ]
    return sorted(out, key=lambda r: (r["run_key"], r["attempt"]))


@pytest.mark.parametrize(
    "execution,policies,trials",
    [
        pytest.param("dynamic", ["force-closure"], 2, id="dynamic-[force-closure]-2"),
        pytest.param(
            "quasi_static", ["supervisor", "force-closure"], 1, id="quasi_static-[supervisor, force-closure]-1"
        ),
    ],
)
@pytest.mark.slow
def test_runs_are_the_same_in_another_process(cli, tmp_path, execution, policies, trials):
    """PhysX on the CPU (one thread, enhanced determinism, a fresh system per heap) repeats a run
    exactly, in another process and with another number of workers; the supervisor runs on
    SAPIEN's state."""
    proto = _run_protocol(tmp_path / "p.yaml", execution, policies, trials)
    code, _, err = cli("run", proto, "--out", tmp_path / "a", "--no-progress")
    assert code == 0, err
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "benchbin.cli.main",
            "run",
            str(proto),
            "--out",
            str(tmp_path / "b"),
            "--no-progress",
            "--workers",
            str(trials),
        ],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr
    a, b = _attempts(tmp_path / "a"), _attempts(tmp_path / "b")
    assert a == b and len(a) >= 2
    meta = json.loads((tmp_path / "a" / "run.json").read_text())
    assert meta["backend"]["name"] == "sapien" and meta["backend"]["engine"].startswith("PhysX")
    assert meta["backend"]["execution"] == execution and "embree" in meta["backend"]["renderer"]
    if execution == "quasi_static":
        sup = [r for r in a if r["run_key"].endswith("/supervisor")]
        assert sup and all(r["success"] for r in sup if r["reason"] != "no_grasp")
