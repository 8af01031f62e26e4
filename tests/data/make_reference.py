"""Regenerate ``reference_trajectories.npz``: the closed loop run as plain Python.

Run as ``NUMBA_DISABLE_JIT=1 python tests/data/make_reference.py``. The file
pins the compiled kernel to the uncompiled code (tests/test_kernel.py).
"""

import os
import sys
from pathlib import Path

import numpy as np

import musculo

if os.environ.get("NUMBA_DISABLE_JIT") != "1":
    sys.exit("run with NUMBA_DISABLE_JIT=1: the reference is the uncompiled code")

CASES = {
    "swing-up/proposed": ("swing-up", "proposed"),
    "swing-down/proposed": ("swing-down", "proposed"),
    "swing-up-limit/proposed": ("swing-up-limit", "proposed"),
    "swing-up-limit/feedforward": ("swing-up-limit", "feedforward"),
}
DURATION = 1.0  # s: long enough for the delayed feedback (T = 0.3 s) to act

arrays = {}
for key, (name, ctrl) in CASES.items():
    sc = musculo.load_scenario(name).with_overrides({"task.duration": DURATION}, controller=ctrl)
    r = musculo.simulate(sc, ctrl)
    for field in ("theta", "dtheta", "alpha", "v"):
        arrays[f"{key}/{field}"] = getattr(r, field)
np.savez_compressed(Path(__file__).with_name("reference_trajectories.npz"), **arrays)
print("wrote", len(arrays), "arrays")
