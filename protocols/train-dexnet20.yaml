# Train the Dex-Net 2.0 GQ-CNN from scratch on the Dex-Net 2.0 dataset (built first if missing; its
# depth is rendered without noise): SGD momentum 0.9, lr 0.01 x0.95 every 0.66 epoch, L2 5e-4, batch
# 64, online Gamma/GP noise, flips and 180-degree rotations, 80/20 image-wise split, 10 epochs,
# keeping the epoch of the best validation AP. Writes models/dexnet-2.0.json + .safetensors.
#   benchbin run protocols/train-dexnet20.yaml --out results/train-dexnet20      (--resume continues)
benchbin: 5
name: train-dexnet20
seed: 20
train:
  model_name: dexnet-2.0
  out_dir: ../models
  dataset:
    path: ../results/dexnet20
    protocol: dataset-dexnet20.yaml
  split: image
  val_fraction: 0.2
  config: {epochs: 10, batch_size: 64, bf16: true, channels_last: true, checkpoint_every_s: 180}
