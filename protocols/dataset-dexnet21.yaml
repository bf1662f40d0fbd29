# The Dex-Net 2.1 dataset: rollouts of the algorithmic supervisor in the heap POMDP (Poisson 5
# objects of random_urdfs train, quasi-static transitions, horizon 50, 5 consecutive failures end a
# rollout) with noise injection: with probability eps a random executable grasp (eps = 0.9 is
# Table 1's "90 % noise"). Every executed action becomes a crop labelled by its reward. The depth is
# rendered with the sensor noise of the POMDP's observation model, so training adds none
# (train.config.depth_noise: if_clean).
#   benchbin run protocols/dataset-dexnet21.yaml --set dataset.eps=0.9 --set dataset.rollouts=10000 --out results/dexnet21-eps0.9
benchbin: 5
name: dataset-dexnet21
seed: 21
backend: {name: pybullet, execution: quasi_static}
objects: {set: random_urdfs, split: train}
stop: {consecutive_failures: 5, max_attempts: 50}
dataset:
  kind: dexnet-2.1
  eps: 0.9
  rollouts: 10000
  heap_poisson: 5
  shard_size: 10000
