"""A SAPIEN 3 (PhysX, CPU) world holding a table and a heap of ObjectAssets.

Physics only: the scene has no render system (a render scene without a Vulkan device crashes the
process), so depth comes from the shared Embree renderer. Every ``reset`` builds a fresh PhysX
system, so a heap never depends on the episodes before it; cooked convex parts are cached by SAPIEN
by file. Objects collide as the same convex parts pybullet uses (benchbin.objects.decompose) with
mass properties from their meshes (benchbin.grasping.inertia).
"""

from __future__ import annotations

import logging
import math

import numpy as np

from ...errors import MeshError
from ...objects.articulated import posed_asset
from ...objects.decompose import collision_parts
from ...grasping.inertia import mass_properties
from ...transforms import matrix_to_quat
from ..heap.engine import rigid_surface
from ..heap.settle import settle
from . import articulated
from .bodies import OBJECT_GROUPS, Body, pose_to_matrix, wxyz
from .require import require_sapien

log = logging.getLogger("benchbin.backends.sapien")


class World:
    def __init__(self, config, gravity: float = -9.81):
        self.sapien = require_sapien()
        self.physx = self.sapien.physx
        self.config = config
        self.gravity = gravity
        self.bodies: dict[int, Body] = {}
        self.friction = 0.5
        self.scene = None
        self.system = None
        self.articulations: list = []  # the gripper's, for solver iterations
        self._by_component: dict = {}
        self.static_boxes: dict = {}  # entity -> WallBox (add_static_box)
        self._iterations = config.solver_iterations
        self._next_key = 0

    def reset(self, friction: float) -> None:
        physx, cfg = self.physx, self.config
        self.close()
        physx.set_scene_config(
            gravity=np.array([0.0, 0.0, self.gravity], dtype=np.float32),
            bounce_threshold=2.0,
            enable_pcm=True,
            enable_tgs=True,
            enable_ccd=False,
            enable_enhanced_determinism=cfg.enhanced_determinism,
            enable_friction_every_iteration=True,
            cpu_workers=0,
        )
        physx.set_shape_config(contact_offset=cfg.contact_offset_m, rest_offset=cfg.rest_offset_m)
        physx.set_body_config(
            solver_position_iterations=cfg.solver_iterations,
            solver_velocity_iterations=cfg.solver_velocity_iterations,
            sleep_threshold=cfg.sleep_threshold,
        )
        self.system = physx.PhysxCpuSystem()
        self.system.timestep = cfg.time_step_s
        self.scene = self.sapien.Scene([self.system])
        self.friction = max(float(friction), 0.0)
        # PhysX averages the two materials of a contact: one material everywhere gives mu per pair
        self.material = physx.PhysxMaterial(self.friction, self.friction, 0.0)
        self._iterations = cfg.solver_iterations
        h = cfg.table_half_extent_m
        table = physx.PhysxRigidStaticComponent()
        shape = physx.PhysxCollisionShapeBox([h, h, 0.025], self.material)
        shape.set_collision_groups(OBJECT_GROUPS)
        table.attach(shape)
        entity = self.sapien.Entity()
        entity.name = "table"
        entity.add_component(table)
        entity.set_pose(self.sapien.Pose([0.0, 0.0, -0.025]))
        self.scene.add_entity(entity)
        self.table = table

    # -- bodies ------------------------------------------------------------------------------------
    def _part_files(self, asset) -> list:
        if self.config.collision == "convex_hull":
            return collision_parts(asset.mesh, convexity=1.0)
        if asset.urdf_path is not None:  # SAPIEN takes no URDF here: its <collision> mesh as its convex
            if asset.urdf_collision is not None:  # pieces (or decomposed), else the visual mesh decomposed
                return collision_parts(asset.urdf_collision, 0.0, exact=True)
            return collision_parts(asset.mesh, asset.convexity)
        return asset.collision_files

    def add(self, asset, position, quat) -> int:
        """Add an object with its body frame at ``position``, ``quat`` (x, y, z, w). A mesh PhysX
        cannot cook into a convex shape is a MeshError naming it."""
        if asset.articulation is not None:  # links and joints (articulated.py)
            return articulated.add_articulated(self, asset, position, quat)
        physx, sapien = self.physx, self.sapien
        comp = physx.PhysxRigidDynamicComponent()
        for f in self._part_files(asset):
            try:
                shape = physx.PhysxCollisionShapeConvexMesh(
                    filename=str(f), scale=[1.0, 1.0, 1.0], material=self.material
                )
            except RuntimeError as exc:
                raise MeshError(
                    asset.source, f"SAPIEN cannot make a convex collision shape of part {f.name}: {exc}"
                ) from None
            shape.set_collision_groups(OBJECT_GROUPS)
            comp.attach(shape)
        mp = mass_properties(asset)
        comp.mass = mp.mass_kg
        comp.cmass_local_pose = sapien.Pose([float(x) for x in mp.com], wxyz(matrix_to_quat(mp.principal_axes)))
        comp.inertia = [float(x) for x in mp.moments]
        comp.linear_damping = self.config.linear_damping
        comp.angular_damping = self.config.angular_damping
        comp.max_depenetration_velocity = self.config.max_depenetration_m_s
        comp.solver_position_iterations = self._iterations
        entity = sapien.Entity()
        entity.name = asset.name
        entity.add_component(comp)
        entity.set_pose(sapien.Pose([float(x) for x in position], wxyz(quat)))
        self.scene.add_entity(entity)
        key = self._next_key
        self._next_key += 1
        mesh = asset.mesh
        self.bodies[key] = Body(
            key,
            asset.name,
            asset,
            comp,
            entity,
            np.asarray(mesh.vertices, dtype=np.float64),
            np.asarray(mesh.faces, dtype=np.int32),
        )
        self._by_component[comp] = key
        return key

    def remove(self, key: int) -> None:
        body = self.bodies.pop(key)
        if body.articulation is not None:
            articulated.remove(self, body)
            return
        self._by_component.pop(body.component, None)
        self.scene.remove_entity(body.entity)

    def add_static_box(self, box) -> object:
        """A static box (benchbin.sim.bins.WallBox: bin walls, the pile box) with the trial's material;
        not a heap body. Gone at the next ``reset``."""
        physx, sapien = self.physx, self.sapien
        comp = physx.PhysxRigidStaticComponent()
        shape = physx.PhysxCollisionShapeBox([float(h) for h in box.half], self.material)
        shape.set_collision_groups(OBJECT_GROUPS)
        comp.attach(shape)
        entity = sapien.Entity()
        entity.name = box.name
        entity.add_component(comp)
        entity.set_pose(sapien.Pose([float(x) for x in box.center], wxyz(box.quat())))
        self.scene.add_entity(entity)
        self.static_boxes[entity] = box
        return entity

    def remove_static(self, entity) -> None:
        self.static_boxes.pop(entity, None)
        self.scene.remove_entity(entity)

    def key_of(self, component) -> int | None:
        """The heap key of a rigid body component (None: not a heap object)."""
        return self._by_component.get(component)

    def pose(self, key: int) -> np.ndarray:
        """world_T_body (the frame the render mesh is in)."""
        return pose_to_matrix(self.bodies[key].entity.get_pose())

    def surface(self, key: int, frame_T_world: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """The body's render surface now, (vertices, faces), in the world frame or ``frame_T_world``'s
        (an articulated body's: every link's mesh at its pose now)."""
        body = self.bodies[key]
        if body.articulation is not None:
            return body.asset.articulation.surface(articulated.joint_values(body), self.pose(key), frame_T_world)
        return rigid_surface(self.pose(key), body, frame_T_world)

    def joint_values(self, key: int) -> np.ndarray | None:
        """An articulated body's joint values now (its articulation's order); None for a rigid one."""
        body = self.bodies[key]
        return None if body.articulation is None else articulated.joint_values(body)

    def set_joint_values(self, key: int, q) -> None:
        articulated.set_joint_values(self.bodies[key], q)

    def posed_asset(self, key: int):
        """The body's asset as it is now: an articulated one at its joint values (objects/articulated.py)."""
        body = self.bodies[key]
        return body.asset if body.articulation is None else posed_asset(body.asset, articulated.joint_values(body))

    def com_pose(self, key: int) -> tuple[np.ndarray, np.ndarray]:
        body = self.bodies[key]
        T = pose_to_matrix(body.entity.get_pose() * body.component.cmass_local_pose)
        return T[:3, 3], matrix_to_quat(T[:3, :3])

    def heap_top(self) -> float:
        top = 0.0
        for body in self.bodies.values():
            if body.articulation is not None:  # every link's box
                top = max(top, articulated.links_top(body))
            else:
                top = max(top, float(body.component.compute_global_aabb_tight()[1][2]))
        return top

    # -- dynamics ----------------------------------------------------------------------------------
    def at_rest(self, keys) -> bool:
        cfg = self.config
        lv, av = cfg.rest_linear_m_s**2, cfg.rest_angular_rad_s**2
        for key in keys:
            c = self.bodies[key].component
            v, w = c.linear_velocity, c.angular_velocity
            if float(v @ v) > lv or float(w @ w) > av:
                return False
            if self.bodies[key].articulation is not None and not articulated.links_still(self.bodies[key], lv, av):
                return False
        return self._all_touching(keys, cfg.rest_touch_m)

    def _all_touching(self, keys, within_m: float) -> bool:
        """Whether every body has a contact point within ``within_m`` of something (a body at the
        still apex of a bounce is slow but in the air)."""
        touching = set()
        for contact in self.contacts():
            if any(float(pt.separation) <= within_m for pt in contact.points):
                touching.update(self._by_component.get(b) for b in contact.bodies)
        return all(k in touching for k in keys)

    def set_solver_iterations(self, n: int) -> None:
        self._iterations = n
        for body in self.bodies.values():
            if body.articulation is not None:
                body.articulation.set_solver_position_iterations(n)
            else:
                body.component.solver_position_iterations = n
        for art in self.articulations:
            art.set_solver_position_iterations(n)

    def step(self, n: int = 1) -> None:
        for _ in range(n):
            self.scene.step()

    def settle(self, min_steps: int | None = None) -> tuple[int, bool]:
        """Step until every body is at rest or ``settle_max_s`` passes (benchbin/backends/heap/settle.py).
        A heap at rest is put to sleep; PhysX wakes what is touched."""
        return settle(self, self.config, min_steps)

    def set_sleeping(self, asleep: bool) -> None:
        for body in self.bodies.values():
            if asleep:
                body.component.put_to_sleep()
            else:
                body.component.wake_up()

    def planar_distance(self, key: int) -> float:
        pos, _ = self.com_pose(key)
        return float(math.hypot(pos[0], pos[1]))

    def outside(self, radius: float) -> list[int]:
        """Bodies beyond the workspace radius, or fallen below the table."""
        out = []
        for key in self.bodies:
            pos, _ = self.com_pose(key)
            if math.hypot(pos[0], pos[1]) > radius or pos[2] < -0.05:
                out.append(key)
        return out

    def contacts(self) -> list:
        return self.system.get_contacts()

    def max_penetration(self) -> float:
        """Largest interpenetration depth among all current contacts (metres, >= 0)."""
        deepest = 0.0
        for contact in self.contacts():
            for pt in contact.points:
                deepest = max(deepest, -float(pt.separation))
        return deepest

    def close(self) -> None:
        """Drop the scene (and with it every PhysX object of the episode)."""
        self.bodies.clear()
        self._by_component.clear()
        self.static_boxes.clear()
        self.articulations.clear()
        self.table = None
        self.scene = None
        self.system = None
        self._next_key = 0
