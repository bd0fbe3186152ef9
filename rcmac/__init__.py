"""rcmac: competitive multi-agent RL on TorchRL, built around multi-AUV hunting.

The Python API (docs/python.md): :func:`train`, :func:`load`, :func:`make_env`,
:func:`evaluate`, :func:`export`. They are imported on first use, so ``import rcmac``
stays light (no torch, no matplotlib).
"""

__version__ = "0.1.0"

__all__ = ["__version__", "compose", "evaluate", "export", "load", "make_env", "train"]

_API = {"train": "rcmac.api", "load": "rcmac.api", "make_env": "rcmac.api",
        "evaluate": "rcmac.api", "compose": "rcmac.api", "export": "rcmac.export"}


def __getattr__(name: str):
    if name in _API:
        import importlib

        module = importlib.import_module(_API[name])
        return getattr(module, "export_policy" if name == "export" else name)
    raise AttributeError(f"module 'rcmac' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(__all__))
