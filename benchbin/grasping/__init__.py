"""Grasp geometry and analysis: image antipodal sampling, contacts, wrench-space metrics."""
