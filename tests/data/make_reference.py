"""Regenerate ``reference_trajectories.npz``: the closed loop run as plain Python.

Run as ``NUMBA_DISABLE_JIT=1 python tests/data/make_reference.py [OUT]``. The
file pins the compiled kernel to the uncompiled code (tests/sim/test_kernel.py).
The tests also run this script into a temporary file: the compiled kernel
must equal that output bit for bit, and the stored file must match it within
rounding (another machine's libm may round a sine differently).
"""

import os
import sys
from pathlib import Path

import numpy as np

import musculo

if os.environ.get("NUMBA_DISABLE_JIT") != "1":
    sys.exit("run with NUMBA_DISABLE_JIT=1: the reference is the uncompiled code")

CASES = {
    "swing-up/proposed": ("swing-up", "proposed", {}),
    "swing-down/proposed": ("swing-down", "proposed", {}),
    "swing-up-limit/proposed": ("swing-up-limit", "proposed", {}),
    "swing-up-limit/feedforward": ("swing-up-limit", "feedforward", {}),
    # Hill-type muscles (SPEC sec. 4b), both mappings; two substeps, so the
    # first stage of a step that starts between samples is pinned too
    "swing-up/proposed/hill-inverse": ("swing-up", "proposed", {"muscles.hill": {}, "sim.substeps": 2}),
    "swing-down/proposed/hill-proportional": (
        "swing-down",
        "proposed",
        {"muscles.hill": {}, "controller.activation": "proportional"},
    ),
}
DURATION = 1.0  # s: long enough for the delayed feedback (T = 0.3 s) to act

arrays = {}
for key, (name, ctrl, overrides) in CASES.items():
    sc = musculo.load_scenario(name).with_overrides({"task.duration": DURATION, **overrides}, controller=ctrl)
    r = musculo.simulate(sc, ctrl)
    fields = ("theta", "dtheta", "alpha", "v") + (("ctrl", "act") if r.ctrl is not None else ())
    for field in fields:
        arrays[f"{key}/{field}"] = getattr(r, field)
out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).with_name("reference_trajectories.npz")
np.savez_compressed(out, **arrays)
print("wrote", len(arrays), "arrays")
