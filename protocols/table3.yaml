# The paper's Table 3 ("Typical" objects) in simulation: image force-closure, Dex-Net 2.0 and
# Dex-Net 2.1 eps = 0.9 on the same heaps (paired trials) of 10 and 20 objects from the typical set
# (50 objects at household size: 25 rigid and opaque, the rest transparent or specular, with moving
# parts, or deformable; `benchbin list objects typical`), 5 trials each, dynamic grasps in pybullet
# (the only backend that simulates the deformable objects). The report shows the paper's Table 3
# beside ours and breaks success, AP and % cleared down by object category and per object, with the
# paper's two failure modes counted.
#   benchbin run protocols/table3.yaml --out results/table3
#   benchbin report results/table3
# Five trials cannot separate these policies (the intervals span tens of points). The larger-N variant,
# 40 trials of each heap size (about 8x the time):
#   benchbin run protocols/table3.yaml --set conditions.0.trials=40 --set conditions.1.trials=40 --out results/table3-n40
# Under the quasi-static judge, only the objects the wrench-space model can judge (rigid bodies; the
# report says which were left out):
#   benchbin run protocols/table3.yaml --set backend.execution=quasi_static --set 'objects.bodies=[rigid]' --out results/table3-qs
# On SAPIEN, which has no deformable bodies, the same with `--set backend.name=sapien --set
# 'objects.bodies=[rigid, articulated]'` (without the filter the protocol is refused, naming the object).
# The heaps are dropped into a bin, as the paper's were: a 40 x 40 cm floor inside 12 cm walls. Since
# version 3 an object is outside the workspace when it leaves the bin's floor (without a bin, 30 % of
# heaps of 20 lost an object beyond W = 0.2 m at the drop; docs/findings/object-sets.md).
benchbin: 5
name: table3
seed: 3
backend: {name: pybullet, execution: dynamic}
sim: {bin: {inner_size_m: [0.4, 0.4], wall_height_m: 0.12}}
objects: {set: typical, split: test}
conditions:
  - {name: heap10, heap: {count: 10}, trials: 5}
  - {name: heap20, heap: {count: 20}, trials: 5}
# the paper's rule: until the heap is empty or 5 failures in a row on the same object; max_attempts
# only bounds a trial that cycles between objects (5 attempts per object of a heap of 20)
stop: {consecutive_failures: 5, max_attempts: 100}
noise: {table_calibration: true}
timing: {robot_cycle_s: 7.2}
policies:
  - {name: force-closure, label: Force Closure, params: {friction: 0.8}}
  - {name: dexnet-2.0, label: Dex-Net 2.0}
  - {name: dexnet-2.1, label: "Dex-Net 2.1 eps=0.9", params: {eps: 0.9}}
report: {reference: Force Closure, paper: table3}
