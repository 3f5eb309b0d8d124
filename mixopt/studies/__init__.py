"""Layer 7: studies (comparison harness, sweeps, validation) writing data and figures to results/."""
