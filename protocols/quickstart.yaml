# The quickstart: two policies on the same simulated heaps of 5 objects from random_urdfs (test
# split), dynamic grasp execution in pybullet. About two minutes on 2 cores.
benchbin: 1
name: quickstart
seed: 7
backend: {name: pybullet, execution: dynamic}
objects: {set: random_urdfs, split: test}
conditions:
  - {name: heap5, heap: {count: 5}, trials: 6}
stop: {consecutive_failures: 5, max_attempts: 20}
timing: {robot_cycle_s: 7.2}
policies: [random, {name: force-closure, params: {friction: 0.8}}]
