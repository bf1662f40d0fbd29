# The Dex-Net 2.0 dataset (singulated objects, for pre-training the GQ-CNN): every training object
# of random_urdfs in its 5 most probable stable poses on the table (probability >= 0.01), seen by 5 sampled
# cameras; the collision-free grasps with axes parallel to the table become 32x32 crops labelled
# robust epsilon > delta. Size: --set dataset.max_datapoints=N stops at exactly N.
#   benchbin run protocols/dataset-dexnet20.yaml --out results/dexnet20
benchbin: 1
name: dataset-dexnet20
seed: 20
# The fingertips 5 mm past the grasp centre (the default until December 2026), which the shipped
# models were built with: pinned so this protocol still rebuilds them (README, "Where the fingertips
# end"). Remove the line to build for the current default, 10 mm.
gripper: {finger_tip_beyond_m: 0.005}
# The judge's friction draws as they were until 24 December 2026 (sigma 0.1, redrawn outside
# [0, 1]; since then the supplement's variance 0.1, clipped at zero, as dex-net draws them: README
# "The judge's friction"), which the shipped models' labels were made with: pinned likewise.
quality: {uncertainty: {friction_sigma: 0.1, friction_draw: truncate}}
# The stop rule as it counted until 24 December 2026 (5 failures in a row on any object; since then
# per target object, as the paper's benchmark: README "Writing a protocol"): pinned likewise.
stop: {failures_on: any}
objects: {set: random_urdfs, split: train}
dataset:
  kind: dexnet-2.0
  min_pose_probability: 0.01
  max_poses: 5
  cameras_per_pose: 5
  pose_grasps: 50
  max_axis_tilt_deg: 5
  shard_size: 10000
