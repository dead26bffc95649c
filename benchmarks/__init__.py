"""Speed and fidelity benchmarks: each prints a table with a ratio against the naive way (or the
exact one), measured in the same run. ``python -m benchmarks.<name> --help`` for each."""
