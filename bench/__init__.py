"""gearwatch benchmarks: ``python -m bench [--quick] [--json]``."""
