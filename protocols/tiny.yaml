# A tiny protocol for tests: 3 primitives, 1 trial per policy, a short horizon.
benchbin: 5
name: tiny
seed: 1
backend: {name: pybullet, execution: dynamic}
objects: {set: primitives}
conditions:
  - {name: heap3, heap: {count: 3}, trials: 1}
stop: {consecutive_failures: 3, max_attempts: 4}
policies: [random, force-closure]
