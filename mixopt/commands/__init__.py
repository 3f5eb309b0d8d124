"""The command-line commands (``mixopt X``; ``python -m benchmarks.X`` from a checkout), one module each."""
