# The 'svm' policy's baseline: a bagging classifier of 50 RBF SVMs (1,000 bootstrap rows each, Platt-scaled) on the first
# 100 principal components of the shipped Dex-Net 2.0 GQ-CNN's fc4 activations, fitted on the
# training split of the Dex-Net 2.1 eps = 0.9 dataset that models/dexnet-2.1-eps0.9 fine-tunes on
# (the same seed, so the same 80/20 image-wise split). Features in bf16, as the policy computes them.
# Writes models/svm.json + models/svm.skops.
#   benchbin run protocols/train-svm.yaml --out results/train-svm
benchbin: 1
name: train-svm
seed: 21
# The fingertips 5 mm past the grasp centre (the default until December 2026), which the shipped
# models were built with: pinned so this protocol still rebuilds them (README, "Where the fingertips
# end"). Remove the line to build for the current default, 10 mm.
gripper: {finger_tip_beyond_m: 0.005}
# The judge's friction draws as they were until 24 December 2026 (sigma 0.1, redrawn outside
# [0, 1]; since then the supplement's variance 0.1, clipped at zero, as dex-net draws them: README
# "The judge's friction"), which the shipped models' labels were made with: pinned likewise.
quality: {uncertainty: {friction_sigma: 0.1, friction_draw: truncate}}
# The stop rule as it counted until 24 December 2026 (5 failures in a row on any object; since then
# per target object, as the paper's benchmark: README "Writing a protocol"): pinned likewise.
stop: {failures_on: any}
train:
  kind: svm
  model_name: svm
  out_dir: ../models
  init: ../models/dexnet-2.0.json
  dataset:
    path: ../results/dexnet21-eps0.9-img4k
    protocol: dataset-dexnet21.yaml
    set: ["dataset.eps=0.9", "dataset.rollouts=4000", "noise.table_calibration=true", "dataset.image_grasps=5"]
  split: image
  val_fraction: 0.2
  baseline: {feature_dtype: bf16}
