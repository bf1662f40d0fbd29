"""How fast: timings of the harness's parts (GQ-CNN, CEM, simulators, datasets, reports, wire)."""
