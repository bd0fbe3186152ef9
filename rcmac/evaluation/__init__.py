"""Evaluation of trained and scripted policies: test episodes, metrics and figures."""
