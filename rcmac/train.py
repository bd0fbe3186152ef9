"""``python -m rcmac.train`` is ``rcmac-train``."""

from rcmac.cli import train

if __name__ == "__main__":
    train()
