# Train the Dex-Net 2.0 GQ-CNN from scratch on the Dex-Net 2.0 dataset (built first if missing):
# SGD momentum 0.9, lr 0.01 x0.95 every 0.66 epoch, L2 5e-4, batch 64, online Gamma/GP noise,
# flips and 180-degree rotations, 80/20 image-wise split, 10 epochs of 120,000 crops (about 45 minutes
# on 2 idle cores at ~480 crops/s). Writes models/dexnet-2.0.json + .safetensors.
#   benchbin run protocols/train-dexnet20.yaml --out results/train-dexnet20      (--resume continues)
# Version 1: the defaults the shipped models were built with (the fingertips 5 mm past the grasp
# centre, the judge's friction sigma 0.1 redrawn outside [0, 1], five failures in a row on any
# object end a trial, pybullet's table a fixed multibody; benchbin/protocol/versions/v1.yaml). Say
# `benchbin: 2` to build for today's defaults instead (docs/protocol-versions.md).
benchbin: 1
name: train-dexnet20
seed: 20
train:
  model_name: dexnet-2.0
  out_dir: ../../models
  dataset:
    path: ../../results/dexnet20-150k
    protocol: dataset-dexnet20.yaml
    set: ["dataset.max_datapoints=150000"]
  split: image
  val_fraction: 0.2
  config: {epochs: 10, batch_size: 64, bf16: true, channels_last: true, checkpoint_every_s: 180}
