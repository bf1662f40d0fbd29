"""noise.table_calibration: the cell divides each image by its depth scale on the known background."""

import numpy as np

from benchbin.backends import make_backend
from benchbin.objects import open_object_set
from benchbin.sim.calibration import calibrate, depth_scale
from benchbin.sim.heap import sample_heap
from builders import make_protocol


def _plane(h=120, w=160):
    v, u = np.mgrid[0:h, 0:w]
    return (0.6 + 0.0005 * v).astype(np.float32)  # a tilted table


def test_the_scale_is_measured_on_the_background_only():
    expected = _plane()
    heap = np.zeros(expected.shape, bool)
    heap[30:90, 40:120] = True
    observed = expected * 1.04
    observed[heap] = 0.55 * 1.04  # objects: far nearer than the table, under the mask
    observed[:5, :5] = 0.0  # holes count neither way
    assert abs(depth_scale(observed, expected, heap) - 1.04) < 1e-6
    fixed, s = calibrate(observed, expected, heap)
    assert abs(s - 1.04) < 1e-6 and fixed.dtype == np.float32
    np.testing.assert_allclose(fixed[~heap & (observed > 0)], expected[~heap & (observed > 0)], rtol=1e-6)


def test_no_estimate_when_the_heap_fills_the_view_or_nothing_is_near_the_background():
    expected = _plane()
    everything = np.ones(expected.shape, bool)
    observed = expected * 0.97
    assert depth_scale(observed, expected, everything) is None
    out, s = calibrate(observed, expected, everything)
    assert s is None and out is observed  # left as it is, and the caller records None
    assert depth_scale(expected * 1.5, expected, np.zeros(expected.shape, bool)) is None  # outside the 20 % band


# quasi-static, with the Gamma depth factor and no GP field
CELL = {"backend": {"name": "pybullet", "execution": "quasi_static"}, "noise": {"gp_prob": 0.0}}


def test_backend_observations_are_calibrated_and_the_scale_recorded():
    for cal in (None, True):
        p = make_protocol(CELL, noise={"table_calibration": cal})
        objs = open_object_set(p.objects)
        b = make_backend(p)
        heap = sample_heap(p, p.conditions[0], objs.valid_names(), 4)
        obs = b.reset(heap, [objs.asset(n) for n in heap.objects])
        clean, labels = b.render()
        bg = (labels < 0) & (clean > 0)
        ratio = np.median(obs.depth[bg] / clean[bg])
        if cal:
            # only the Gamma factor (no GP field here): divided out exactly
            assert abs(ratio - 1.0) < 1e-5
            assert len(obs.info["depth_scale"]) == 1 and abs(obs.info["depth_scale"][0] - 1.0) > 1e-3
        else:
            assert abs(ratio - 1.0) > 1e-3 and "depth_scale" not in obs.info
        b.close()


def test_unset_is_none_in_the_protocol_dump():
    assert make_protocol(CELL).model_dump()["noise"]["table_calibration"] is None
    assert make_protocol(CELL, noise={"table_calibration": True}).model_dump()["noise"]["table_calibration"] is True


def test_attempts_record_the_scale(cli, tmp_path):
    import benchbin
    from conftest import write

    proto = write(
        tmp_path / "p.yaml",
        "benchbin: 2\nname: cal\nseed: 3\nobjects: {set: primitives}\n"
        "backend: {name: pybullet, execution: quasi_static}\nnoise: {table_calibration: true}\n"
        "conditions: [{name: c, heap: {count: 2}, trials: 1}]\npolicies: [random]\n"
        "stop: {max_attempts: 2}\n",
    )
    code, out, err = cli("run", str(proto), "--out", str(tmp_path / "run"), "--workers", "1")
    assert code == 0, err
    df = benchbin.load_run(tmp_path / "run").attempts
    scales = [info["depth_scale"] for info in df["info"]]
    assert scales and all(len(s) == 1 and 0.8 < s[0] < 1.2 for s in scales)
