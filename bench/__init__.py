"""benchbin's benchmarks, run from the repository root as ``python -m bench.<folder>.<script>``:
``perf`` (how fast), ``experiments`` (measurements that make a finding), ``analysis`` (reading runs
and datasets that exist). ``figures`` and ``heap_attempts`` are shared by the folders; see
bench/README.md."""
