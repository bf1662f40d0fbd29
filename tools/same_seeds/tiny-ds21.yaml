benchbin: 1
name: seeds-ds21
seed: 5
objects: {set: primitives}
backend: {name: pybullet, execution: quasi_static}
stop: {consecutive_failures: 3, max_attempts: 6}
dataset: {kind: dexnet-2.1, eps: 0.5, rollouts: 3, heap_poisson: 3, shard_size: 4}
