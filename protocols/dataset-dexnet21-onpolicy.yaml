# On-policy Dex-Net 2.1 data (not the paper's; an option): rollouts of a learned policy, by default
# the shipped Dex-Net 2.1 eps = 0.9, in the same heap POMDP as dataset-dexnet21.yaml (Poisson 5
# objects of random_urdfs train, quasi-static transitions, horizon 50, 5 consecutive failures end a
# rollout), observed by the same calibrating cell, each state also giving 5 of the image policies'
# own candidates labelled by the quasi-static model. Its executed actions are the learner's own top
# choices, including the ones it repeats after they failed, labelled by their reward: the data
# DAgger collects (Ross et al. 2011), which the supervisor's rollouts never show.
#   benchbin run protocols/dataset-dexnet21-onpolicy.yaml --out results/dexnet21-onpolicy --workers 2
benchbin: 5
name: dataset-dexnet21-onpolicy
seed: 22
backend: {name: pybullet, execution: quasi_static}
objects: {set: random_urdfs, split: train}
stop: {consecutive_failures: 5, max_attempts: 50}
noise: {table_calibration: true}
dataset:
  kind: dexnet-2.1
  rollout_policy: {name: dexnet-2.1, params: {eps: 0.9}}
  rollouts: 500
  heap_poisson: 5
  image_grasps: 5
  shard_size: 10000
