"""benchbin: benchmark and evaluation harness for robot bin-picking grasp policies."""

__version__ = "0.1.0"
