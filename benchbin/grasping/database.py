"""The per-object grasp database: up to 100 distinct antipodal grasps per object, each with its
epsilon and robust epsilon, cached on disk.

An entry is keyed by the object's mesh content and the whole config (sampler, quality model,
opening, friction, format version), so it is rebuilt exactly when either changes. Entries are
``.npz`` files written atomically and loaded with a format and shape check.
"""

from __future__ import annotations

import io
import json
import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator
from pydantic_core import to_json

from ..cache import atomic_write_bytes, cache_root, content_key
from ..errors import InputError
from .mesh_sampler import SamplerConfig, sample_grasps
from .robust import QualityConfig, grasp_quality

log = logging.getLogger("benchbin.grasping")
FORMAT = 1


class GraspDatabaseError(InputError):
    """A grasp database file is unreadable, of another format version, or inconsistent."""


class DatabaseConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")
    sampler: SamplerConfig = Field(default_factory=SamplerConfig)
    quality: QualityConfig = Field(default_factory=QualityConfig)
    width_m: float = Field(0.05, gt=0, description="jaw opening (the gripper's maximum)")
    friction: float = Field(0.5, ge=0, le=1, description="mean friction of the stored robust epsilon")

    @field_validator("quality")
    @classmethod
    def _epsilon_model(cls, q: QualityConfig) -> QualityConfig:
        """A database stores robust epsilon, which ``quality.resistance`` (a test on a posed object)
        leaves unchanged: it is dropped, so one database and one cache key serve both judges."""
        return q if q.resistance is None else q.model_copy(update={"resistance": None})


@dataclass
class ObjectGrasps:
    name: str
    key: str
    centers: np.ndarray  # (n, 3) mesh (body) frame
    axes: np.ndarray  # (n, 3) unit
    width_m: float
    friction: float
    epsilon: np.ndarray  # (n,)
    robust_epsilon: np.ndarray  # (n,)
    contacts: np.ndarray  # (n, 2, 3)
    normals: np.ndarray  # (n, 2, 3) inward
    build_s: float = 0.0

    def __len__(self) -> int:
        return len(self.centers)

    def to_bytes(self) -> bytes:
        buf = io.BytesIO()
        meta = {
            "format": FORMAT,
            "name": self.name,
            "key": self.key,
            "width_m": self.width_m,
            "friction": self.friction,
            "build_s": self.build_s,
        }
        np.savez(
            buf,
            meta=np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8),
            centers=self.centers,
            axes=self.axes,
            epsilon=self.epsilon,
            robust_epsilon=self.robust_epsilon,
            contacts=self.contacts,
            normals=self.normals,
        )
        return buf.getvalue()

    @classmethod
    def load(cls, path: Path) -> "ObjectGrasps":
        try:
            with np.load(path, allow_pickle=False) as z:
                meta = json.loads(bytes(z["meta"]).decode())
                arrays = {k: z[k] for k in ("centers", "axes", "epsilon", "robust_epsilon", "contacts", "normals")}
        except FileNotFoundError:
            raise GraspDatabaseError(f"{path}: file not found") from None
        except Exception as exc:
            raise GraspDatabaseError(f"{path}: not a grasp database ({type(exc).__name__}: {exc})") from None
        if meta.get("format") != FORMAT:
            raise GraspDatabaseError(f"{path}: format {meta.get('format')} but this benchbin reads format {FORMAT}")
        n = len(arrays["centers"])
        shapes = {
            "centers": (n, 3),
            "axes": (n, 3),
            "epsilon": (n,),
            "robust_epsilon": (n,),
            "contacts": (n, 2, 3),
            "normals": (n, 2, 3),
        }
        for k, shape in shapes.items():
            if arrays[k].shape != shape:
                raise GraspDatabaseError(f"{path}: {k} has shape {arrays[k].shape}, expected {shape}")
        return cls(
            meta["name"],
            meta["key"],
            width_m=meta["width_m"],
            friction=meta["friction"],
            build_s=meta.get("build_s", 0.0),
            **arrays,
        )


# Settings a key leaves out while they hold these values: each came after the first databases were
# built, with a value that reproduces what came before it, so those databases keep their keys.
# Frozen: a later setting enters the key whatever its value (a new default is a new protocol version).
_KEY_LEAVES_OUT = {
    ("quality", "resistance"): None,
    ("quality", "contacts", "pad_tip_m"): None,
    ("quality", "uncertainty", "friction_draw"): "truncate",
}


def key_json(cfg: DatabaseConfig) -> str:
    """The config as database keys hold it: its JSON less the settings above at their old values."""
    data = cfg.model_dump(mode="json")
    for (*sections, leaf), value in _KEY_LEAVES_OUT.items():
        node = data
        for name in sections:
            node = node.get(name) if isinstance(node, dict) else None
        if isinstance(node, dict) and leaf in node and node[leaf] == value:
            del node[leaf]
    return to_json(data).decode()  # as pydantic writes a model's JSON


def entry_key(asset, cfg: DatabaseConfig) -> str:
    return content_key(asset.mesh_key(), key_json(cfg), f"format{FORMAT}")


def entry_path(asset, cfg: DatabaseConfig) -> Path:
    return cache_root() / "grasps" / f"{entry_key(asset, cfg)}.npz"


def build_object_grasps(asset, cfg: DatabaseConfig) -> ObjectGrasps:
    import time

    t0 = time.perf_counter()
    key = entry_key(asset, cfg)
    rng = np.random.default_rng(int(key[:8], 16))  # deterministic per (mesh, config)
    caster = asset.raycaster()
    centers, axes = sample_grasps(asset.mesh, caster, cfg.width_m, cfg.sampler, cfg.quality.contacts, rng)
    if len(centers):
        q = grasp_quality(caster, centers, axes, cfg.width_m, cfg.friction, cfg.quality, rng)
        eps, robust, pts, nrm = q.epsilon, q.robust_epsilon, q.contacts.points, q.contacts.normals
    else:
        eps = robust = np.zeros(0)
        pts = nrm = np.zeros((0, 2, 3))
    return ObjectGrasps(
        asset.name, key, centers, axes, cfg.width_m, cfg.friction, eps, robust, pts, nrm, time.perf_counter() - t0
    )


def load_or_build(asset, cfg: DatabaseConfig) -> ObjectGrasps:
    path = entry_path(asset, cfg)
    if path.exists():
        try:
            return ObjectGrasps.load(path)
        except GraspDatabaseError as exc:
            log.warning("rebuilding the grasp database entry of %s: %s", asset.name, exc)
    db = build_object_grasps(asset, cfg)
    atomic_write_bytes(path, db.to_bytes())
    return db


def _build_one(args):
    objset, name, cfg = args
    asset = objset.asset(name)
    return name, load_or_build(asset, cfg)


def build_set(objset, names: list[str], cfg: DatabaseConfig, workers: int = 1):
    """Build (or load) the entries of many objects, in a process pool when workers > 1; yields
    (name, ObjectGrasps) as each finishes."""
    jobs = [(objset, n, cfg) for n in names]
    if workers <= 1:
        yield from map(_build_one, jobs)
        return
    import multiprocessing as mp

    method = "fork" if "fork" in mp.get_all_start_methods() else "spawn"
    with mp.get_context(method).Pool(workers) as pool:
        yield from pool.imap_unordered(_build_one, jobs)
