"""The package list: ``rcmac`` and its subpackages, plus ``rcmac.conf``, which is the
repository's top-level ``conf/`` (mapped by ``[tool.setuptools.package-dir]`` in
pyproject.toml) with one subpackage per config group folder. Everything else is in
pyproject.toml."""

from pathlib import Path

from setuptools import find_packages, setup

HERE = Path(__file__).resolve().parent
CONF = ["rcmac.conf"] + sorted(
    "rcmac.conf." + ".".join(p.relative_to(HERE / "conf").parts)
    for p in (HERE / "conf").rglob("*") if p.is_dir() and any(p.glob("*.yaml")))

setup(packages=find_packages(where=str(HERE), include=["rcmac", "rcmac.*"]) + CONF)
