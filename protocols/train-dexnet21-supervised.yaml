# Table 1's "GQ-CNN supervised": a GQ-CNN trained from scratch on the eps = 0.9 Dex-Net 2.1 dataset
# (no Dex-Net 2.0 pre-training). Not shipped (protocols/table1.yaml builds it when it is missing).
#   benchbin run protocols/train-dexnet21-supervised.yaml --out results/train-dexnet21-supervised
include: train-dexnet21-base.yaml
name: train-dexnet21-supervised
train:
  model_name: dexnet-2.1-supervised
  out_dir: ../results/models
  init: null
  config: {frozen_conv: false, epochs: 25, decay_epochs: 0.66, feature_copies: 1, batch_size: 64, bf16: true,
           channels_last: true, checkpoint_every_s: 180}
