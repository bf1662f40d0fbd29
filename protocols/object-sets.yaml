# How well an object set tells policies apart (issue 34): random, image force-closure, Dex-Net 2.1
# eps = 0.9 and the algorithmic supervisor on the same 60 heaps of 5 (paired trials), dynamic grasps,
# calibrated depth. One run per object set and judge:
#   benchbin run protocols/object-sets.yaml --out results/object-sets/household-dynamic
#   benchbin run protocols/object-sets.yaml --set backend.execution=quasi_static --out results/object-sets/household-qs
#   benchbin run protocols/object-sets.yaml --set objects.set=random_urdfs --out results/object-sets/random_urdfs-dynamic
#   benchbin run protocols/object-sets.yaml --set objects.set=typical --set 'objects.bodies=[rigid]' ...
# then `python -m bench.analysis.discrimination results/object-sets/*` gives the spread from random to
# the supervisor and how many policy pairs' paired 95 % intervals exclude 0 (docs/findings/object-sets.md).
# Objects are at their own size: household and typical at household scale, random_urdfs fitted to
# the gripper (its only size).
benchbin: 5
name: object-sets
seed: 34
backend: {name: pybullet, execution: dynamic}
objects: {set: household, split: test}
conditions:
  - {name: heap5, heap: {count: 5}, trials: 60}
stop: {consecutive_failures: 5, max_attempts: 30}
noise: {table_calibration: true}
timing: {robot_cycle_s: 7.2}
policies:
  - random
  - {name: force-closure, label: Force Closure, params: {friction: 0.8}}
  - {name: dexnet-2.1, label: "Dex-Net 2.1 eps=0.9", params: {eps: 0.9}}
  - supervisor
report: {reference: random}
