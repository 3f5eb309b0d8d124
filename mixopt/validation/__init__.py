"""Layer 8: the model against independent tools: MuJoCo, PyNite FE, eigenvalues, step convergence, D-H calibration, fatigue."""
