"""The layers import downwards only: config loads no numba, sim loads neither matplotlib nor mujoco."""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "musculo"
#: Bottom to top; a module may import only from its own layer or below. ``control``
#: (what the controller computes before a run: u_f and the internal force) sits on
#: the physics and under the simulation that packs it. ``envs``
#: (the Gymnasium environments) sits just above ``run``: it steps the built-in
#: plant and the controller of ``sim``, and nothing of musculo needs it, so that
#: gymnasium stays an optional extra.
LAYERS = [
    "errors",
    "protocol",
    "version",
    "files",
    "_sources",
    "_jit",
    "config",
    "physics",
    "control",
    "sim",
    "mujoco",
    "run",
    "envs",
    "sweep",
    "analysis",
    "figures",
    "paper",
    "cli",
]
#: The one kind of import allowed to point upwards: a result's plot() hands itself to the plot module
#: (Result; StabilityResult and StabilityChart), lazily, inside the method.
# a result's plot() draws it with the figures layer, imported when called
UPWARD_ALLOWED = {
    ("sim/result.py", "figures"),
    ("sim/batch.py", "figures"),
    ("analysis/stability/_surface.py", "figures"),
    ("sweep/atlas.py", "figures"),
    ("analysis/field.py", "figures"),
    ("analysis/tune.py", "figures"),
    ("analysis/equilibrium.py", "figures"),
    ("mujoco/chain_result.py", "figures"),
    ("mujoco/chain_field.py", "figures"),
    ("mujoco/chain_map.py", "figures"),
    ("mujoco/chain_stability.py", "figures"),
    ("sweep/chain_atlas.py", "figures"),
    ("analysis/chain_tune.py", "figures"),
}


def loaded_after(module: str) -> set[str]:
    code = f"import sys; import {module}; print(' '.join(sorted(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    return set(out.split())


def test_config_layer_loads_no_numba():
    mods = loaded_after("musculo.config")
    assert not any(m == "numba" or m.startswith("numba.") for m in mods)
    assert "musculo.sim" not in mods and "musculo.physics" not in mods


@pytest.mark.parametrize("module", ["musculo.sim", "musculo"])
def test_sim_layer_loads_neither_matplotlib_nor_mujoco(module):
    mods = loaded_after(module)
    assert not any(m.split(".")[0] in ("matplotlib", "mujoco", "gymnasium") for m in mods)


def _layer(path: Path) -> str:
    rel = path.relative_to(PACKAGE)
    return rel.parts[0].removesuffix(".py")


def _imports(path: Path):
    tree = ast.parse(path.read_text(encoding="utf-8"))
    package = path.relative_to(PACKAGE).parts[:-1]
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.level > 0:
            base = list(package[: len(package) - (node.level - 1)])
            target = base + (node.module.split(".") if node.module else [])
            if target:
                yield target[0]
            else:  # "from . import x" at the top
                yield from (a.name for a in node.names)


def test_no_module_imports_a_higher_layer():
    rank = {name: i for i, name in enumerate(LAYERS)}
    wrong = []
    for path in PACKAGE.rglob("*.py"):
        if path.name == "__main__.py" or path == PACKAGE / "__init__.py":
            continue
        own = _layer(path)
        for target in _imports(path):
            if target in rank and rank[target] > rank[own]:
                rel = path.relative_to(PACKAGE).as_posix()
                if (rel, target) not in UPWARD_ALLOWED:
                    wrong.append(f"{rel} imports {target}")
    assert wrong == []
