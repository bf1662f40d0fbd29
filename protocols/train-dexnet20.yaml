# Train the Dex-Net 2.0 GQ-CNN from scratch on the Dex-Net 2.0 dataset (built first if missing):
# SGD momentum 0.9, lr 0.01 x0.95 every 0.66 epoch, L2 5e-4, batch 64, online Gamma/GP noise,
# flips and 180-degree rotations, 80/20 image-wise split, 10 epochs of 120,000 crops (about 45 minutes
# on 2 idle cores at ~480 crops/s). Writes models/dexnet-2.0.json + .safetensors.
#   benchbin run protocols/train-dexnet20.yaml --out results/train-dexnet20      (--resume continues)
benchbin: 1
name: train-dexnet20
seed: 20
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
  model_name: dexnet-2.0
  out_dir: ../models
  dataset:
    path: ../results/dexnet20-150k
    protocol: dataset-dexnet20.yaml
    set: ["dataset.max_datapoints=150000"]
  split: image
  val_fraction: 0.2
  config: {epochs: 10, batch_size: 64, bf16: true, channels_last: true, checkpoint_every_s: 180}
