# The 'rf' policy's baseline: a random forest of 50 trees of depth 10 (features per split and leaf
# size swept on a fifth of the training rows, train.baseline.tune) on the first
# 100 principal components of the shipped Dex-Net 2.0 GQ-CNN's fc4 activations, fitted on the
# training split of the Dex-Net 2.1 eps = 0.9 dataset that models/dexnet-2.1-eps0.9 fine-tunes on
# (the same seed, so the same 80/20 image-wise split). Features in bf16, as the policy computes them.
# Writes models/rf.json + models/rf.skops.
#   benchbin run protocols/train-rf.yaml --out results/train-rf
benchbin: 5
name: train-rf
seed: 21
train:
  kind: rf
  model_name: rf
  out_dir: ../models
  init: ../models/dexnet-2.0.json
  dataset:
    path: ../results/dexnet21-eps0.9-img4k
    protocol: dataset-dexnet21.yaml
    set: ["dataset.eps=0.9", "dataset.rollouts=4000", "noise.table_calibration=true", "dataset.image_grasps=5"]
  split: image
  val_fraction: 0.2
  baseline: {feature_dtype: bf16}
