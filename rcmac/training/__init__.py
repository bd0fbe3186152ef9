"""Competitive training: one algorithm per group, collector, replay, checkpoints."""
