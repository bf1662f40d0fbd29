# The Dex-Net 2.0 dataset (singulated objects, for pre-training the GQ-CNN): every training object
# of random_urdfs (fitted to the 5 cm gripper, as the paper's 1,500 meshes were) in its 5 most
# probable stable poses on the table (probability >= 0.01), seen by 5 sampled cameras; the
# collision-free grasps with axes parallel to the table become 32x32 crops labelled robust epsilon >
# delta: 239,605 datapoints, 44.4 % positive. Size: --set dataset.max_datapoints=N stops at exactly N
# (jobs run object by object, so a cap leaves out the last objects). The depth is rendered without noise: as Dex-Net
# 2.0's dataset, whose training adds the Gamma and Gaussian-process noise to each crop online
# (train-dexnet20.yaml), so the network sees the sensor noise once, freshly drawn every epoch.
#   benchbin run protocols/dataset-dexnet20.yaml --out results/dexnet20
benchbin: 5
name: dataset-dexnet20
seed: 20
objects: {set: random_urdfs, split: train}
noise: {enabled: false}
dataset:
  kind: dexnet-2.0
  min_pose_probability: 0.01
  max_poses: 5
  cameras_per_pose: 5
  pose_grasps: 50
  max_axis_tilt_deg: 5
  shard_size: 10000
