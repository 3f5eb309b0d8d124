"""Layer 9: studies (the paper's studies and the benchmark suite) writing data and figures to results/."""
