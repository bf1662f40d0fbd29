# Shared by the Dex-Net 2.1 fine-tuning protocols (train-dexnet21-eps*.yaml): start from the
# Dex-Net 2.0 model, freeze its conv layers (their features are computed once), train fc3, pc1,
# fc4 and fc5 for 10 epochs, SGD momentum 0.9, lr 0.01 x0.95 per epoch, 80/20 image-wise split.
# Version 1: the defaults the shipped models were built with (the fingertips 5 mm past the grasp
# centre, the judge's friction sigma 0.1 redrawn outside [0, 1], five failures in a row on any
# object end a trial, pybullet's table a fixed multibody; benchbin/protocol/versions/v1.yaml). Say
# `benchbin: 2` to build for today's defaults instead (docs/protocol-versions.md).
benchbin: 1
name: train-dexnet21
seed: 21
train:
  model_name: dexnet-2.1-eps0.9
  out_dir: ../../models
  init: ../../models/dexnet-2.0.json
  dataset:
    path: ../../results/dexnet21-eps0.9-cal8k
    protocol: dataset-dexnet21.yaml
    set: ["dataset.eps=0.9", "dataset.rollouts=8000", "noise.table_calibration=true"]
  split: image
  val_fraction: 0.2
  config: {frozen_conv: true, epochs: 10, decay_epochs: 1.0, feature_copies: 2, batch_size: 64, bf16: true,
           channels_last: true, checkpoint_every_s: 180}
