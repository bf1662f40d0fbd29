# Dex-Net 2.1 at eps = 0.9: fine-tune the Dex-Net 2.0 GQ-CNN on 8,000 rollouts of the supervisor
# with 90 % noise, observed by a cell that calibrates each image's depth scale on the table
# (noise.table_calibration, as protocols/table2.yaml evaluates). Writes
# models/dexnet-2.1-eps0.9.json + .safetensors.
#   benchbin run protocols/train-dexnet21-eps0.9.yaml --out results/train-dexnet21-eps0.9
include: train-dexnet21-base.yaml
name: train-dexnet21-eps0.9
train:
  model_name: dexnet-2.1-eps0.9
  dataset:
    path: ../results/dexnet21-eps0.9-cal8k
    set: ["dataset.eps=0.9", "dataset.rollouts=8000", "noise.table_calibration=true"]
