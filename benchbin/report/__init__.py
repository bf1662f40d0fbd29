"""Metrics and reports from run directories."""
