import os
from pathlib import Path

import numpy as np
import pytest

import builders
from builders import REPO_ROOT

ROOT = REPO_ROOT  # the name test modules import from here


MAX_WORKERS = 8  # pytest-xdist's `-n auto` (pyproject addopts): one worker a core, at most this many


def pytest_xdist_auto_num_workers(config):
    """``-n auto``: a worker for each core this process may run on, at most MAX_WORKERS (each worker
    holds its own imports, about 1 GB with torch and the engines)."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    return max(1, min(cores, MAX_WORKERS))


@pytest.fixture(scope="session", autouse=True)
def _cache_dir(tmp_path_factory):
    """A private cache (convex decompositions, grasp databases, object-set verdicts) for the whole
    test session, one for all xdist workers (the cache's writes are atomic, a racing writer's copy
    wins), so a 900-object split is validated and a mesh decomposed about once a session, not once a
    worker."""
    old = os.environ.get("BENCHBIN_CACHE")
    base = tmp_path_factory.getbasetemp()
    shared = base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base
    cache = shared / "benchbin-cache"
    cache.mkdir(parents=True, exist_ok=True)
    os.environ["BENCHBIN_CACHE"] = str(cache)
    yield
    if old is None:
        os.environ.pop("BENCHBIN_CACHE", None)
    else:
        os.environ["BENCHBIN_CACHE"] = old


@pytest.fixture
def cli(capsys, tmp_path_factory, monkeypatch):
    """Run the CLI in-process: returns (exit code, stdout, stderr). It runs in a scratch working
    directory, so default outputs (``reports/<run>``) never land in the repository."""
    from benchbin.cli.main import main

    monkeypatch.chdir(tmp_path_factory.mktemp("cwd"))

    def run(*args):
        code = main([str(a) for a in args])
        out, err = capsys.readouterr()
        return code, out, err

    return run


@pytest.fixture
def make_protocol():
    """The protocol builder (``builders.make_protocol``): a validated Protocol from the minimal base
    deep-merged with the sections given."""
    return builders.make_protocol


@pytest.fixture
def protocol_file(tmp_path):
    """``protocol_file(**sections)``: that protocol written as ``tmp_path / "protocol.yaml"`` (or to
    ``path=`` when given); returns the path."""

    def write_protocol(*layers, path=None, count=None, **sections):
        return builders.protocol_file(path or tmp_path / "protocol.yaml", *layers, count=count, **sections)

    return write_protocol


@pytest.fixture
def tiny_protocol():
    return ROOT / "protocols" / "tiny.yaml"


def write(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def run_with_policy(cli, tmp_path: Path, name: str, cls, protocol_text: str, workers: int = 1):
    """Register the policy class ``cls`` as ``name``, run ``protocol_text`` through the CLI into
    ``tmp_path / "r"`` and unregister it; the run must succeed: (attempt records, trial records)."""
    import json

    from benchbin import registry

    registry.policies.register(name, cls)
    try:
        proto = write(tmp_path / "p.yaml", protocol_text)
        code, _, err = cli("run", proto, "--out", tmp_path / "r", "--workers", workers, "--no-progress")
    finally:
        registry.policies.unregister(name)
    assert code == 0, err
    return tuple(
        [json.loads(line) for line in (tmp_path / "r" / f).read_text().splitlines()]
        for f in ("attempts.jsonl", "trials.jsonl")
    )


def box_scene(width=640, height=480, f=525.0, table=0.7, box_half=(0.02, 0.03), box_height=0.04, tilt_deg=0.0):
    """A synthetic depth image: a table plane (tilted by ``tilt_deg`` about the camera's x axis)
    with one box on it, and its intrinsics."""
    from benchbin.types import CameraIntrinsics

    intr = CameraIntrinsics(f, f, (width - 1) / 2, (height - 1) / 2, width, height)
    v, u = np.indices((height, width))
    depth = table / (1.0 + np.tan(np.radians(tilt_deg)) * (v - intr.cy) / f)
    x = (u - intr.cx) * table / f
    y = (v - intr.cy) * table / f
    inside = (np.abs(x) < box_half[0]) & (np.abs(y) < box_half[1])
    depth = np.where(inside, table - box_height, depth).astype(np.float32)
    return depth, intr, inside


def plan_ok(pol, obs, seed=0):
    """The policy's plan on ``obs`` after ``reset(seed)``, asserted to be a finite GraspPlan with q in [0, 1]."""
    from benchbin.types import GraspPlan

    pol.reset(seed)
    plan = pol.plan(obs)
    assert isinstance(plan, GraspPlan), pol.last_failure
    assert plan.grasp.is_finite() and 0.0 <= plan.q <= 1.0
    return plan


def registered_policies(targets: dict):
    """Generator for a fixture: register the policies of ``targets`` (name -> "module:Class") that
    the registry lacks (entry points in pyproject.toml take effect on reinstall), yield, unregister them."""
    from benchbin import registry

    added = [n for n in targets if n not in registry.policies.names()]
    for n in added:
        registry.policies.register(n, targets[n])
    yield
    for n in added:
        registry.policies.unregister(n)


@pytest.fixture
def needs_native_bf16():
    """Skips the test where the CPU has no native bf16 (AVX512-BF16 / AMX), where bf16 inference and
    training are refused (tests of that refusal patch the check, so they run everywhere)."""
    from benchbin_policies.gqcnn.config import _bf16_supported

    if not _bf16_supported():
        pytest.skip("this CPU has no native bf16 (AVX512-BF16 / AMX): bf16 is refused here")


def one_blas_thread():
    """Generator for a fixture: BLAS on one thread while it is active (PCA's SVD through a 2-thread
    OpenBLAS on 2 busy shared cores spins: seconds instead of ms)."""
    from threadpoolctl import threadpool_limits

    with threadpool_limits(1, user_api="blas"):
        yield
