"""Reading what exists: a stored run's failures, two runs' trial-by-trial disagreement, a dataset's
executed actions."""
