# Dex-Net 2.1 at eps = 0.1: fine-tune the Dex-Net 2.0 GQ-CNN on 2,000 rollouts of the supervisor
# with 10 % noise, calibrated images, plus 5 of the image policies' own candidates per state
# labelled by the quasi-static model (the eps = 0.9 recipe). Writes models/dexnet-2.1-eps0.1.json + .safetensors.
#   benchbin run protocols/train-dexnet21-eps0.1.yaml --out results/train-dexnet21-eps0.1
include: train-dexnet21-base.yaml
name: train-dexnet21-eps0.1
train:
  model_name: dexnet-2.1-eps0.1
  dataset:
    path: ../../results/dexnet21-eps0.1-img2k
    set: ["dataset.eps=0.1", "dataset.rollouts=2000", "noise.table_calibration=true", "dataset.image_grasps=5"]
