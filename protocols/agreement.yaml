# How far the two judges of a grasp agree: the supervisor's (model-robust) grasps, image
# force-closure's and random grasps executed by the dynamic gripper on heaps of 1, 5 and 10
# random_urdfs test objects; every attempt also records the quasi-static model's verdict of the
# same grasp on the same heap (info.model_verdict, info.quasi_static).
#   benchbin run protocols/agreement.yaml --out results/agreement
#   benchbin agreement results/agreement [--by condition|friction]
benchbin: 5
name: agreement
seed: 13
backend: {name: pybullet, execution: dynamic}
objects: {set: random_urdfs, split: test}
conditions:
  - {name: heap1, heap: {count: 1}, trials: 40}
  - {name: heap5, heap: {count: 5}, trials: 20}
  - {name: heap10, heap: {count: 10}, trials: 10}
stop: {consecutive_failures: 5, max_attempts: 30}
policies:
  - supervisor
  - {name: force-closure, params: {friction: 0.8}}
  - random
report: {reference: supervisor}
