"""The CUDA path (training, inference, the chain's --device): refused with a clear error where torch
sees no GPU, as on every machine the tests run on; the settings reach the stages. Exercised on a
GPU with bench/gpu/check_cuda_path.py when the device tool lends one."""

import numpy as np
import pytest
import torch

from benchbin.errors import InputError
from benchbin.learn.data import ArrayData
from benchbin.learn.gqcnn import GQCNN
from benchbin.learn.infer import Scorer
from benchbin.learn.train import config_from_dict, train
from benchbin.reproduce import Chain, shipped_stages
from benchbin.reproduce.scales import SCALES

no_gpu = pytest.mark.skipif(torch.cuda.is_available(), reason="a GPU is here: the refusal does not apply")


def _device(override: str) -> bool:
    """Does a --set text set a device (the chain's folder may hold the word in its path)?"""
    return "config.device=" in override or '"device": ' in override


def _data(n=64):
    rng = np.random.default_rng(0)
    crops = (0.7 + rng.normal(0, 0.01, (n, 32, 32))).astype(np.float32)
    return ArrayData(crops, np.full(n, 0.69, np.float32), (np.arange(n) % 2).astype(np.uint8))


@no_gpu
def test_training_on_cuda_without_a_gpu_is_refused(tmp_path):
    config = config_from_dict({"device": "cuda", "epochs": 1, "batch_size": 32})
    with pytest.raises(InputError, match="device: cuda, but torch sees no CUDA device"):
        train(GQCNN(), _data(), _data(32), config, tmp_path)
    assert not list(tmp_path.iterdir())  # refused before anything is written


@no_gpu
def test_scoring_on_cuda_without_a_gpu_is_refused():
    with pytest.raises(InputError, match="device cuda, but torch sees no CUDA device"):
        Scorer(GQCNN(), device="cuda")
    with pytest.raises(InputError, match="device must be cpu or cuda"):
        Scorer(GQCNN(), device="tpu")


def test_the_chain_s_device_reaches_its_gqcnn_stages(tmp_path):
    chain = Chain(out=tmp_path, scale=SCALES["reduced"], stages=shipped_stages(), device="cuda")
    on = {s.name: s.overrides(chain) for s in chain.stages if hasattr(s, "overrides")}
    assert (
        "train.config.device=cuda" in on["train-dexnet20"] and "train.config.device=cuda" in on["train-dexnet21-eps0.9"]
    )
    assert not any(_device(o) for o in on["train-svm"] + on["dataset-dexnet20"])
    table2 = chain.stage("table2").load(chain)
    devices = {e.key: e.params.get("device") for e in table2.policy_entries()}
    assert devices["Dex-Net 2.1 eps=0.9"] == "cuda" and devices["Force Closure"] is None
    cpu = Chain(out=tmp_path, scale=SCALES["reduced"], stages=shipped_stages())
    assert not any(_device(o) for s in cpu.stages if hasattr(s, "overrides") for o in s.overrides(cpu))
