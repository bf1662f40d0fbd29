# Shared by the Dex-Net 2.1 fine-tuning protocols (train-dexnet21-eps*.yaml): start from the
# Dex-Net 2.0 model, freeze its conv layers (their features are computed once), train fc3, pc1,
# fc4 and fc5 for 10 epochs, SGD momentum 0.9, lr 0.01 x0.95 per epoch, 80/20 image-wise split.
benchbin: 1
name: train-dexnet21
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
  model_name: dexnet-2.1-eps0.9
  out_dir: ../models
  init: ../models/dexnet-2.0.json
  dataset:
    path: ../results/dexnet21-eps0.9-cal8k
    protocol: dataset-dexnet21.yaml
    set: ["dataset.eps=0.9", "dataset.rollouts=8000", "noise.table_calibration=true"]
  split: image
  val_fraction: 0.2
  config: {frozen_conv: true, epochs: 10, decay_epochs: 1.0, feature_copies: 2, batch_size: 64, bf16: true,
           channels_last: true, checkpoint_every_s: 180}
