"""rcmac: competitive multi-agent RL on TorchRL, built around multi-AUV hunting."""

__version__ = "0.1.0"
