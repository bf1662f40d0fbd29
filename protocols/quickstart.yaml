# The quickstart: two policies on the same simulated heaps (paired trials) of objects from
# random_urdfs' test split, dynamic grasp execution in pybullet. About a minute on 2 cores
# (plus ~20 s the first time, for convex decompositions that are then cached).
benchbin: 5
name: quickstart
seed: 7
backend: {name: pybullet, execution: dynamic}
objects: {set: random_urdfs, split: test}
conditions:
  - {name: heap5, heap: {count: 5}, trials: 10}
  - {name: heap10, heap: {count: 10}, trials: 4}
stop: {consecutive_failures: 5, max_attempts: 25}
timing: {robot_cycle_s: 7.2}
policies: [random, {name: force-closure, params: {friction: 0.8}}]
