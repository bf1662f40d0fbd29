# Dex-Net 2.1 at eps = 0.9: fine-tune the Dex-Net 2.0 GQ-CNN on 2,000 rollouts of the supervisor
# with 90 % noise. Writes models/dexnet-2.1-eps0.9.json + .safetensors.
#   benchbin run protocols/train-dexnet21-eps0.9.yaml --out results/train-dexnet21-eps0.9
include: train-dexnet21-base.yaml
name: train-dexnet21-eps0.9
train:
  model_name: dexnet-2.1-eps0.9
  dataset:
    path: ../results/dexnet21-eps0.9
    set: ["dataset.eps=0.9", "dataset.rollouts=2000"]
