# The Dex-Net 2.0 dataset (singulated objects, for pre-training the GQ-CNN): every object of the
# household set's train split (real sizes, as the paper's models learned from) in its 5 most probable
# stable poses on the table (probability >= 0.01), seen by 30 sampled cameras, 100 grasps a pose; the collision-free grasps
# with axes parallel to the table become 32x32 crops labelled robust epsilon > delta. Size:
# --set dataset.max_datapoints=N stops at exactly N. The depth is rendered without noise: as Dex-Net
# 2.0's dataset, whose training adds the Gamma and Gaussian-process noise to each crop online
# (train-dexnet20.yaml), so the network sees the sensor noise once, freshly drawn every epoch.
#   benchbin run protocols/dataset-dexnet20.yaml --out results/dexnet20
benchbin: 4
name: dataset-dexnet20
seed: 20
objects: {set: household, split: train}
noise: {enabled: false}
dataset:
  kind: dexnet-2.0
  min_pose_probability: 0.01
  max_poses: 5
  cameras_per_pose: 30
  pose_grasps: 100
  max_axis_tilt_deg: 5
  shard_size: 10000
