# The Dex-Net 2.0 dataset (singulated objects, for pre-training the GQ-CNN): every training object
# of random_urdfs in its 5 most probable stable poses on the table (probability >= 0.01), seen by 5 sampled
# cameras; the collision-free grasps with axes parallel to the table become 32x32 crops labelled
# robust epsilon > delta. Size: --set dataset.max_datapoints=N stops at exactly N.
#   benchbin run protocols/dataset-dexnet20.yaml --out results/dexnet20
# Version 1: the defaults the shipped models were built with (the fingertips 5 mm past the grasp
# centre, the judge's friction sigma 0.1 redrawn outside [0, 1], five failures in a row on any
# object end a trial, pybullet's table a fixed multibody; benchbin/protocol/versions/v1.yaml). Say
# `benchbin: 2` to build for today's defaults instead (docs/protocol-versions.md).
benchbin: 1
name: dataset-dexnet20
seed: 20
objects: {set: random_urdfs, split: train}
dataset:
  kind: dexnet-2.0
  min_pose_probability: 0.01
  max_poses: 5
  cameras_per_pose: 5
  pose_grasps: 50
  max_axis_tilt_deg: 5
  shard_size: 10000
