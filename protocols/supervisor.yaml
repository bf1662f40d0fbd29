# The algorithmic supervisor (full state + grasp database) against the image baselines, judged by
# the paper's quasi-static wrench-space model. Run the same heaps physically with
# `--set backend.execution=dynamic` to see how well the model predicts a simulated lift.
benchbin: 5
name: supervisor
seed: 11
backend: {name: pybullet, execution: quasi_static}
objects: {set: random_urdfs, split: test}
conditions:
  - {name: heap5, heap: {count: 5}, trials: 10}
  - {name: heap10, heap: {count: 10}, trials: 5}
stop: {consecutive_failures: 5, max_attempts: 30}
policies: [supervisor, force-closure, random]
