# Shared by the Dex-Net 2.1 fine-tuning protocols (train-dexnet21-eps*.yaml): start from the
# Dex-Net 2.0 model, freeze its conv layers (their features are computed once, for each of the four
# symmetries of every crop, one drawn per row and step as gqcnn's online flips), train fc3, pc1,
# fc4 and fc5 for 10 epochs, SGD momentum 0.9, lr 0.01 x0.95 per epoch, 80/20 image-wise split,
# no added depth noise (the datasets are rendered with it; gqcnn's fine-tuning config turns its
# noise off), keeping the epoch of the best validation AP.
benchbin: 5
name: train-dexnet21
seed: 21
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
  config: {frozen_conv: true, epochs: 10, decay_epochs: 1.0, feature_copies: symmetries, feature_cache: disk,
           batch_size: 64, bf16: true, channels_last: true, checkpoint_every_s: 180}
