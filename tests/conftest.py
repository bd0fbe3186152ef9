"""Test-session settings."""

import os

import torch

# pytest -n 2 runs two workers on a 2-core machine: one torch thread each avoids
# oversubscribing the cores (four spinning threads on two cores run several times slower)
if os.environ.get("PYTEST_XDIST_WORKER"):
    torch.set_num_threads(1)
