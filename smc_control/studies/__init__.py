"""Studies on the batched loop: gain tuning, Monte Carlo robustness, their cluster, the thesis."""
