"""Running protocols: expansion into trial jobs, the trial loop, executors, resume."""
