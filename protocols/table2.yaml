# The paper's Table 2 ("Basic" heaps) in simulation: image force-closure, Dex-Net 2.0 and Dex-Net 2.1
# at eps = 0.1, 0.5, 0.9 on the same heaps (paired trials) of random_urdfs' test objects, heaps of
# 5 (20 trials) and 10 (10 trials), dynamic grasp execution. Uses the shipped models (models/).
#   benchbin run protocols/table2.yaml --out results/table2
#   benchbin run protocols/table2.yaml --set backend.execution=quasi_static --out results/table2-qs
#   benchbin report results/table2
benchbin: 5
name: table2
seed: 2
backend: {name: pybullet, execution: dynamic}
objects: {set: random_urdfs, split: test}
conditions:
  - {name: heap5, heap: {count: 5}, trials: 20}
  - {name: heap10, heap: {count: 10}, trials: 10}
stop: {consecutive_failures: 5, max_attempts: 50}
# The cell measures each image's depth scale on its known table and divides it out (README, "Depth-scale
# calibration"): without it the noise model's one Gamma factor per image moves every policy's grasps
# by ~2 cm along the optical axis. --set noise.table_calibration=false for the paper's POMDP as is.
noise: {table_calibration: true}
timing: {robot_cycle_s: 7.2}
policies:
  - {name: force-closure, label: Force Closure, params: {friction: 0.8}}
  - {name: dexnet-2.0, label: Dex-Net 2.0}
  - {name: dexnet-2.1, label: "Dex-Net 2.1 eps=0.1", params: {eps: 0.1}}
  - {name: dexnet-2.1, label: "Dex-Net 2.1 eps=0.5", params: {eps: 0.5}}
  - {name: dexnet-2.1, label: "Dex-Net 2.1 eps=0.9", params: {eps: 0.9}}
report: {reference: Force Closure, paper: table2}
