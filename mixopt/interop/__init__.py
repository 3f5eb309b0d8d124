"""Bridges to independent engines (MuJoCo), used by validation, tests and benchmarks."""
