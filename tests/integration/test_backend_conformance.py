"""The conformance suite (benchbin.testing) over every registered backend, and proof that its
checks catch backends that break the contract."""

import dataclasses

import numpy as np
import pytest

from benchbin import registry
from benchbin.backends.pybullet import PybulletBackend
from benchbin.testing import BACKEND_CHECKS, check_backend, run_check, skip_reason


@pytest.mark.parametrize("check", list(BACKEND_CHECKS))
@pytest.mark.parametrize("backend", registry.backends.names())
def test_backend_conforms(backend, check):
    why = skip_reason(backend)
    if why:
        pytest.skip(why)
    note = run_check(backend, check)
    if note is not None:
        pytest.skip(note)


@pytest.fixture
def registered():
    names = []

    def register(name, cls):
        registry.backends.register(name, cls)
        names.append(name)

    yield register
    for n in names:
        registry.backends.unregister(n)


class _KeepsFarObjects(PybulletBackend):
    """Ignores W: nothing is ever outside."""

    def __init__(self, protocol, config):
        super().__init__(protocol, config)
        self.world.outside = lambda radius: []


class _WrongFriction(PybulletBackend):
    """Reports a friction other than the heap spec's."""

    def state(self):
        st = super().state()
        st.friction += 0.1
        return st


class _NoisyEverywhere(PybulletBackend):
    """Its 'noiseless' images are not: the depth disagrees with the state."""

    def observe(self):
        obs = super().observe()
        obs.depth = obs.depth + np.float32(0.004)
        return obs


class _OneViewOnly(PybulletBackend):
    """Ignores camera.views: only the primary camera."""

    def observe(self):
        obs = super().observe()
        obs.views = None
        return obs


class _WallsUnseen(PybulletBackend):
    """Builds the bin's walls but renders only the table."""

    def reset(self, heap, assets):
        from benchbin.sim.render import table_depth

        super().reset(heap, assets)
        h = self.config.table_half_extent_m
        self._views = [(cam, table_depth(cam.intrinsics, cam.pose, 0.0, h), T) for cam, _, T in self._views]
        return self.observe()


def test_checks_catch_broken_backends(registered):
    registered("unseen", _WallsUnseen)
    with pytest.raises(AssertionError, match=r"\[unseen\] bin: bin wall \+y: depth 0.600 m where its top is 0.520 m"):
        run_check("unseen", "bin")
    registered("oneview", _OneViewOnly)
    with pytest.raises(AssertionError, match=r"\[oneview\] views: reset\(\): 1 views, the protocol asks for 2"):
        run_check("oneview", "views")
    registered("far", _KeepsFarObjects)
    registered("friction", _WrongFriction)
    registered("noisy", _NoisyEverywhere)
    with pytest.raises(AssertionError, match=r"\[far\] workspace: 2 objects after dropping one inside"):
        run_check("far", "workspace")
    with pytest.raises(AssertionError, match=r"\[friction\] same_seed_same_heap: the friction is not the heap spec's"):
        run_check("friction", "same_seed_same_heap")
    with pytest.raises(AssertionError, match=r"\[noisy\] depth_matches_state: a heap pixel lies .* mm from every"):
        run_check("noisy", "depth_matches_state")


def test_leak_check_catches_kept_engine_instances(registered):
    pytest.importorskip("sapien")
    from benchbin.backends.sapien import SapienBackend

    class Leaky(SapienBackend):
        """Keeps every episode's PhysX scene alive."""

        def __init__(self, protocol, config):
            super().__init__(protocol, config)
            kept, close = [], self.world.close
            self.world.close = lambda: (kept.append(self.world.scene), close())

    registered("leaky", Leaky)
    with pytest.raises(AssertionError, match=r"\[leaky\] resets_do_not_leak: .*(live Python objects|memory grew)"):
        run_check("leaky", "resets_do_not_leak")


def test_check_backend_names_every_check_and_skips_what_does_not_apply(registered, monkeypatch):
    class Stateless(PybulletBackend):
        grants_state = False

        def info(self):
            return dataclasses.replace(super().info(), name="stateless")

    registered("stateless", Stateless)
    monkeypatch.setattr(
        "benchbin.testing.backend.BACKEND_CHECKS",
        {k: v for k, v in BACKEND_CHECKS.items() if k in ("contract", "depth_matches_state")},
    )
    assert check_backend("stateless") == {
        "contract": "ok",
        "depth_matches_state": "skipped: backend 'stateless' does not grant state",
    }


def test_skip_reason_names_what_a_backend_needs(registered):
    class Remote(PybulletBackend):
        requires_external = "a rig server (benchbin rig serve)"

    registered("remote", Remote)
    assert skip_reason("remote") == "backend 'remote' needs a rig server (benchbin rig serve)"
    assert skip_reason("pybullet") is None
