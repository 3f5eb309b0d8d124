"""Layer 7: the reusable benchmark harness: resumable runner, records and atomic io, statistics, ranking check, plotting."""
