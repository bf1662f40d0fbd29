benchbin: 1
name: same-seeds-train
seed: 20
train:
  model_name: same-seeds-gqcnn
  out_dir: OUT/models
  dataset: {path: OUT/ds20, protocol: tiny-ds.yaml}
  split: image
  val_fraction: 0.2
  config: {epochs: 1, batch_size: 16, checkpoint_every_s: 0}
