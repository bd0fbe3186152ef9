"""Loss modules (one per algorithm), TorchRL ``LossModule`` subclasses."""

from rcmac.modules.policy import RCMACPolicy
from rcmac.objectives.rcmac import RCMACLoss

__all__ = ["RCMACLoss", "RCMACPolicy"]
