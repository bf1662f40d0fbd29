# Dex-Net 2.1 at eps = 0.9: fine-tune the Dex-Net 2.0 GQ-CNN on 4,000 rollouts of the supervisor
# with 90 % noise, observed by a cell that calibrates each image's depth scale on the table
# (noise.table_calibration, as protocols/table2.yaml evaluates), plus 5 of the image policies' own
# candidates per state labelled by the quasi-static model (dataset.image_grasps: what the network
# ranks at plan time; README "Training datasets"). Writes models/dexnet-2.1-eps0.9.json + .safetensors.
#   benchbin run protocols/train-dexnet21-eps0.9.yaml --out results/train-dexnet21-eps0.9
include: train-dexnet21-base.yaml
name: train-dexnet21-eps0.9
train:
  model_name: dexnet-2.1-eps0.9
  dataset:
    path: ../results/dexnet21-eps0.9-img4k
    set: ["dataset.eps=0.9", "dataset.rollouts=4000", "noise.table_calibration=true", "dataset.image_grasps=5"]
