# The Dex-Net 2.1 dataset: rollouts of the algorithmic supervisor in the heap POMDP (Poisson 5
# objects of random_urdfs train, quasi-static transitions, horizon 50, 5 consecutive failures end a
# rollout) with noise injection: with probability eps a random executable grasp (eps = 0.9 is
# Table 1's "90 % noise"). Every executed action becomes a crop labelled by its reward.
#   benchbin run protocols/dataset-dexnet21.yaml --set dataset.eps=0.9 --set dataset.rollouts=10000 --out results/dexnet21-eps0.9
benchbin: 1
name: dataset-dexnet21
seed: 21
# The fingertips 5 mm past the grasp centre (the default until December 2026), which the shipped
# models were built with: pinned so this protocol still rebuilds them (README, "Where the fingertips
# end"). Remove the line to build for the current default, 10 mm.
gripper: {finger_tip_beyond_m: 0.005}
# The table a fixed multibody (pybullet's setting until 24 December 2026; since then a static
# rigid body, on which heaps settle alike but differ in detail), as
# the shipped models were built with: pinned for the same reason.
backend: {name: pybullet, execution: quasi_static, params: {static_maximal_coordinates: false}}
# The judge's friction draws as they were until 24 December 2026 (sigma 0.1, redrawn outside
# [0, 1]; since then the supplement's variance 0.1, clipped at zero, as dex-net draws them: README
# "The judge's friction"), which the shipped models' labels were made with: pinned likewise.
quality: {uncertainty: {friction_sigma: 0.1, friction_draw: truncate}}
objects: {set: random_urdfs, split: train}
# The stop rule as it counted until 24 December 2026 (5 failures in a row on any object; since then
# per target object, as the paper's benchmark: README "Writing a protocol"): pinned likewise.
stop: {consecutive_failures: 5, max_attempts: 50, failures_on: any}
dataset:
  kind: dexnet-2.1
  eps: 0.9
  rollouts: 10000
  heap_poisson: 5
  shard_size: 10000
