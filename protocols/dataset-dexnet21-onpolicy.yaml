# On-policy Dex-Net 2.1 data (not the paper's; an option): rollouts of a learned policy, by default
# the shipped Dex-Net 2.1 eps = 0.9, in the same heap POMDP as dataset-dexnet21.yaml (Poisson 5
# objects of random_urdfs train, quasi-static transitions, horizon 50, 5 consecutive failures end a
# rollout), observed by the same calibrating cell, each state also giving 5 of the image policies'
# own candidates labelled by the quasi-static model. Its executed actions are the learner's own top
# choices, including the ones it repeats after they failed, labelled by their reward: the data
# DAgger collects (Ross et al. 2011), which the supervisor's rollouts never show.
#   benchbin run protocols/dataset-dexnet21-onpolicy.yaml --out results/dexnet21-onpolicy --workers 2
benchbin: 1
name: dataset-dexnet21-onpolicy
seed: 22
# The fingertips 5 mm past the grasp centre (the default until December 2026), which the README's
# on-policy figures were measured with (and the rolled-out model trained with): pinned so this
# protocol still makes that dataset. Remove the line to build for the current default, 10 mm.
gripper: {finger_tip_beyond_m: 0.005}
# The table a fixed multibody (pybullet's setting until 24 December 2026; since then a static
# rigid body, on which heaps settle alike but differ in detail), as
# the README's on-policy figures were measured with: pinned for the same reason.
backend: {name: pybullet, execution: quasi_static, params: {static_maximal_coordinates: false}}
# The judge's friction draws as they were until 24 December 2026 (sigma 0.1, redrawn outside
# [0, 1]; since then the supplement's variance 0.1, clipped at zero, as dex-net draws them: README
# "The judge's friction"), which the shipped models' labels were made with: pinned likewise.
quality: {uncertainty: {friction_sigma: 0.1, friction_draw: truncate}}
objects: {set: random_urdfs, split: train}
# The stop rule as it counted until 24 December 2026 (5 failures in a row on any object; since then
# per target object, as the paper's benchmark: README "Writing a protocol"): pinned likewise.
stop: {consecutive_failures: 5, max_attempts: 50, failures_on: any}
noise: {table_calibration: true}
dataset:
  kind: dexnet-2.1
  rollout_policy: {name: dexnet-2.1, params: {eps: 0.9}}
  rollouts: 500
  heap_poisson: 5
  image_grasps: 5
  shard_size: 10000
