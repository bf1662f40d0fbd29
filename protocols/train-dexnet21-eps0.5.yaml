# Dex-Net 2.1 at eps = 0.5: fine-tune the Dex-Net 2.0 GQ-CNN on 2,000 rollouts of the supervisor
# with 50 % noise. Writes models/dexnet-2.1-eps0.5.json + .safetensors.
#   benchbin run protocols/train-dexnet21-eps0.5.yaml --out results/train-dexnet21-eps0.5
include: train-dexnet21-base.yaml
name: train-dexnet21-eps0.5
train:
  model_name: dexnet-2.1-eps0.5
  dataset:
    path: ../results/dexnet21-eps0.5
    set: ["dataset.eps=0.5", "dataset.rollouts=2000"]
