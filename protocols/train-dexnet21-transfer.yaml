# Table 1's "GQ-CNN transfer": the Dex-Net 2.0 GQ-CNN fine-tuned (conv layers frozen) on the paper's
# eps = 0.9 Dex-Net 2.1 dataset alone (8,000 calibrated rollouts, executed actions only), the
# dataset Table 1 classifies. (The shipped dexnet-2.1 eps 0.9 policy model also trains on the image
# policies' own candidates: protocols/train-dexnet21-eps0.9.yaml.) Writes results/models/.
#   benchbin run protocols/train-dexnet21-transfer.yaml --out results/train-dexnet21-transfer
include: train-dexnet21-base.yaml
name: train-dexnet21-transfer
train:
  model_name: dexnet-2.1-transfer
  out_dir: ../results/models
  dataset:
    path: ../results/dexnet21-eps0.9-cal8k
    set: ["dataset.eps=0.9", "dataset.rollouts=8000", "noise.table_calibration=true"]
