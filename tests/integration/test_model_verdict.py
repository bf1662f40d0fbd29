"""Dynamic attempts record the quasi-static model's verdict of the same grasp on the same heap."""

import numpy as np
import pytest

from benchbin.backends import make_backend
from benchbin.objects import open_object_set
from benchbin.sim.camera import sample_camera
from benchbin.sim.heap import HeapSpec
from benchbin.types import Grasp3D
from builders import make_protocol

DOWN = np.array([0.0, 0.0, -1.0])


@pytest.fixture(scope="module")
def prims():
    return open_object_set(make_protocol(count=2).objects)


def _heap(b, prims, names, friction=0.5):
    cam = sample_camera(b.protocol.camera, np.random.default_rng(0))
    xy = [np.array([0.0, 0.0]), np.array([0.0, 0.1])][: len(names)]
    heap = HeapSpec(0, names, xy, [np.array([0, 0, 0, 1.0])] * len(names), friction, cam)
    b.reset(heap, [prims.asset(n) for n in names])
    return b.state().objects


def _grasps(objs):
    x = objs[0].pose[:3, 3]
    across = np.array([1.0, 0.0, 0.0])
    return {
        "centre": Grasp3D(x.copy(), across, DOWN, 0.05),  # across the 30 mm side through the centre of mass
        "table": Grasp3D(np.array([x[0], x[1], 0.002]), across, DOWN, 0.05),  # fingertips below the table
        "air": Grasp3D(np.array([x[0], x[1] - 0.1, 0.03]), across, DOWN, 0.05),  # jaws close on nothing
        "low_friction": Grasp3D(x.copy(), across, DOWN, 0.05),
    }


@pytest.mark.parametrize("case", ["centre", "table", "air", "low_friction"])
def test_recorded_verdict_is_what_quasi_static_execution_returns(prims, case):
    names = ["box_30x40x60", "cylinder_r20_h40"]
    friction = 0.03 if case == "low_friction" else 0.5
    qs = make_backend(make_protocol(count=2, backend={"execution": "quasi_static"}))
    g = _grasps(_heap(qs, prims, names, friction))[case]
    expected = qs.execute(g)
    qs.close()
    dyn = make_backend(make_protocol(count=2, backend={"execution": "dynamic"}))
    objs = _heap(dyn, prims, names, friction)
    assert np.allclose(_grasps(objs)[case].center, g.center)  # the same heap, so the same grasp
    out = dyn.execute(g)
    v = out.info["quasi_static"]
    assert out.info["model_verdict"] is expected.success is v["success"]
    assert v["reason"] == expected.reason
    if "robust_epsilon" in expected.info:
        assert v["robust_epsilon"] == pytest.approx(expected.info["robust_epsilon"], rel=1e-12)
    else:
        assert v["robust_epsilon"] is None
    dyn.close()


def test_verdicts_of_the_known_cases(prims):
    dyn = make_backend(make_protocol(count=2, backend={"execution": "dynamic"}))
    g = _grasps(_heap(dyn, prims, ["box_30x40x60"]))
    air = dyn.execute(g["air"])
    assert air.reason == "missed" and air.info["quasi_static"]["reason"] == "missed" and not air.info["model_verdict"]
    deep = dyn.execute(g["table"])
    assert deep.info["quasi_static"]["reason"] == "collision" and deep.info["model_verdict"] is False
    centre = dyn.execute(g["centre"])
    assert centre.success and centre.info["model_verdict"] is True
    assert centre.info["quasi_static"]["robust_epsilon"] > dyn.protocol.quality.metric.threshold
    dyn.close()


def test_verdict_can_be_turned_off(prims):
    dyn = make_backend(make_protocol(count=2, backend={"execution": "dynamic", "params": {"model_verdict": False}}))
    g = _grasps(_heap(dyn, prims, ["box_30x40x60"]))["centre"]
    out = dyn.execute(g)
    assert out.success and "model_verdict" not in out.info and "quasi_static" not in out.info
    assert dyn.info().params["model_verdict"] is False
    dyn.close()
