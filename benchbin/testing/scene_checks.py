"""The conformance checks of what a backend renders: depth that lies on the objects at their
state poses, the extra camera views of ``camera.views``, and the walls of ``sim.bin`` in the image
and in the world.
"""

from __future__ import annotations

import numpy as np
import trimesh

from ..sim.bins import bin_walls
from ..sim.views import fixed_views
from .harness import BOX, Harness, Skip, world_points


def check_depth_matches_state(h: Harness) -> None:
    """Deprojected heap pixels lie on the objects' surfaces at their state poses, the rest on the table."""
    b = h.backend(noise={"enabled": False})
    if not type(b).grants_state:
        raise Skip(f"backend {h.name!r} does not grant state")
    heap, assets = h.heap(b.protocol, 2)
    obs = b.reset(heap, assets)
    rng = np.random.default_rng(0)
    heap_pts = world_points(obs, obs.segmask & (obs.depth > 0))
    assert len(heap_pts) > 0, "no heap pixel in view"
    heap_pts = heap_pts[rng.choice(len(heap_pts), size=min(300, len(heap_pts)), replace=False)]
    dist = np.full(len(heap_pts), np.inf)
    for o in b.state().objects:
        mesh = o.asset.mesh.copy()
        mesh.apply_transform(o.pose)
        _, d, _ = trimesh.proximity.closest_point(mesh, heap_pts)
        dist = np.minimum(dist, d)
    assert dist.max() < 1e-3, f"a heap pixel lies {1000 * dist.max():.2f} mm from every object's surface"
    table_pts = world_points(obs, ~obs.segmask & (obs.depth > 0))
    assert np.abs(table_pts[:, 2] - b.state().table_z).max() < 1e-3, "a table pixel is off the table plane"


def check_views(h: Harness) -> None:
    """``camera.views``: every observation carries each view (depth, intrinsics, pose), primary first,
    the primary being the observation's own image."""
    views = [{"distance_m": 0.7, "polar_deg": 0.0}, {"distance_m": 0.6, "polar_deg": 30.0, "azimuth_deg": 120.0}]
    b = h.backend(camera={**h.protocol().camera.model_dump(exclude_none=True), "views": views})
    heap, assets = h.heap(b.protocol, 2)
    assert heap.views is not None and len(heap.views) == 2, "the heap spec does not hold the protocol's views"
    for where, obs in (("reset()", b.reset(heap, assets)), ("observe()", b.observe())):
        got = obs.all_views()
        assert len(got) == 2, f"{where}: {len(got)} views, the protocol asks for 2"
        assert got[0].depth is obs.depth or np.array_equal(got[0].depth, obs.depth), (
            f"{where}: the first view is not the observation's own image"
        )
        for i, (v, spec) in enumerate(zip(got, heap.views)):
            assert v.camera_pose is not None and np.allclose(v.camera_pose, spec.pose, atol=1e-9), (
                f"{where}: view {i} is not at the heap spec's pose"
            )
            shape = (v.intrinsics.height, v.intrinsics.width)
            assert v.depth.shape == shape and v.depth.dtype == np.float32, (
                f"{where}: view {i} depth is not {shape} float32"
            )
            assert np.isfinite(v.depth).all() and (v.depth > 0).mean() > 0.5, f"{where}: view {i} sees no table"


def check_bin(h: Harness) -> None:
    """``sim.bin``: the walls stand where the protocol puts them, in the depth image (not the segmask)
    and in the world (an object dropped against a wall stays inside)."""
    spec = {"inner_size_m": [0.16, 0.12], "wall_height_m": 0.08, "pose": {"xy_m": [0.01, -0.01], "yaw_deg": 10.0}}
    b = h.backend(
        sim={"bin": spec},
        noise={"enabled": False},
        camera={**h.protocol().camera.model_dump(exclude_none=True), "views": [{"distance_m": 0.6, "polar_deg": 0.0}]},
    )
    walls = bin_walls(b.protocol.sim.bin)
    inner = walls[2].pose()  # the +x wall's frame: a box dropped 3 cm inside it, falling against it
    drop = (inner @ np.array([-0.0325, 0.0, 0.0, 1.0]))[:2]
    heap, assets = h.placed(b.protocol, [BOX], [drop])
    heap.views = fixed_views(b.protocol.camera, b.protocol.sim, heap.camera.intrinsics)
    heap.camera = heap.views[0]
    obs = b.reset(heap, assets)
    assert b.num_objects() == 1, "the box dropped inside the bin left it"
    T = np.linalg.inv(obs.camera_pose)
    for w in walls:
        top = T[:3, :3] @ (w.center + np.array([0.0, 0.0, w.half[2]])) + T[:3, 3]
        u, v = (int(round(x)) for x in obs.intrinsics.project(top[None])[0])
        assert abs(float(obs.depth[v, u]) - top[2]) < 0.002, (
            f"{w.name}: depth {obs.depth[v, u]:.3f} m where its top is {top[2]:.3f} m from the camera"
        )
        assert obs.segmask is None or not obs.segmask[v, u], f"{w.name} is in the segmask"
    if type(b).grants_state:
        st = b.state()
        assert len(st.obstacles) == 4, f"state() lists {len(st.obstacles)} obstacles, the bin has 4 walls"
        R = np.linalg.inv(walls[2].pose())
        x = (R @ np.append(st.objects[0].pose[:3, 3], 1.0))[0]
        assert x < -walls[2].half[0], f"the box went into the +x wall ({x:.3f} m from its middle)"
