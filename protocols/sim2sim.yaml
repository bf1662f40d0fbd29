# Sim-to-sim: the quickstart's heaps and policies in SAPIEN 3's PhysX. The same seed gives the same
# heaps (objects, drop poses, friction, cameras) in every engine, so run it on both and line them up:
#   benchbin run protocols/sim2sim.yaml --out results/sim2sim-sapien
#   benchbin run protocols/sim2sim.yaml --set backend.name=pybullet --out results/sim2sim-pybullet
#   benchbin report results/sim2sim-pybullet results/sim2sim-sapien      # by condition and policy
#   python -m bench.analysis.sim2sim_trials results/sim2sim-pybullet results/sim2sim-sapien   # trial by trial
# (--set backend.execution=quasi_static compares the engines' settling alone: the judge is shared.)
benchbin: 5
include: quickstart.yaml
name: sim2sim
backend: {name: sapien, execution: dynamic}
