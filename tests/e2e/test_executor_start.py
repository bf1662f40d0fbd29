"""The local pool forks workers only from a process that has not used Embree (its TBB pool does not
survive a fork); run-time registrations reach workers that do not fork."""

import subprocess
import sys

import pytest

from benchbin import registry
from benchbin.errors import PluginLoadError

PROBE = """
import numpy as np, trimesh
from benchbin.run.executor import start_method
before = start_method()
from benchbin.grasping.raycast import Raycaster
Raycaster(trimesh.creation.box((0.1, 0.1, 0.1))).first_hits(np.zeros((1, 3)), np.array([[0, 0, 1.0]]))
print(before, start_method())
"""


def test_fork_until_embree_is_used_then_a_forkserver():
    out = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["fork", "forkserver"]


def test_runtime_registrations_travel_or_are_refused_by_name(monkeypatch):
    class Local:  # defined in a function: no worker process can import it
        pass

    registry.policies.register("here-only", Local)
    registry.policies.register("by-path", "benchbin_policies.random:RandomPolicy")
    try:
        snap = registry.runtime_snapshot()
        assert snap["policies"]["here-only"] is Local and snap["policies"]["by-path"].endswith(":RandomPolicy")
        with pytest.raises(PluginLoadError, match="policy 'here-only' was registered at run time"):
            registry.runtime_snapshot(portable=True)
    finally:
        registry.policies.unregister("here-only")
        registry.policies.unregister("by-path")
    registry.restore_runtime({"policies": {"by-path": "benchbin_policies.random:RandomPolicy"}})
    try:
        assert registry.policies.load("by-path").name == "random"
    finally:
        registry.policies.unregister("by-path")
