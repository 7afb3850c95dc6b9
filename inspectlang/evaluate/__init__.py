"""Experiments against the simulator's ground truth: ours vs the baseline, as tables and figures."""
