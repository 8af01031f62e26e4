"""musculo's arm as Gymnasium environments (needs the extra: ``pip install "musculo[gym]"``).

Importing this package registers, for :func:`gymnasium.make` and
:func:`gymnasium.make_vec` (``vectorization_mode="vector_entry_point"``):

* ``musculo/SwingUp-v0`` and ``musculo/SwingDown-v0``: the paper's two motions;
* ``musculo/CenterOut-v0``: 8 targets 10 cm around (0, 0.3) m, the vertical,
  delayed variant of the usual centre-out reaching task (gravity in the
  plane of the movement, the camera 0.3 s late).

Observation, action, reward, termination and truncation are described in
:mod:`musculo.envs.env`; :class:`MusculoVectorEnv` steps many arms in one
compiled parallel loop; :class:`PaperPolicy` is the paper's controller as a
policy. Importing :mod:`musculo` does not import this package (nor gymnasium).
"""

from __future__ import annotations

try:
    import gymnasium
except ImportError:  # pragma: no cover - the extra is installed in the tests
    raise ImportError('musculo.envs needs gymnasium: pip install "musculo[gym]"') from None

from .chain_env import ChainReachEnv
from .env import EnvSetup, MusculoEnv, ResetNeeded
from .policy import PaperPolicy
from .tasks import TASKS, EnvTask
from .vector import MusculoVectorEnv

__all__ = [
    "ChainReachEnv",
    "IDS",
    "TASKS",
    "EnvSetup",
    "EnvTask",
    "MusculoEnv",
    "MusculoVectorEnv",
    "PaperPolicy",
    "ResetNeeded",
]

#: The registered Gymnasium ids, by task name.
IDS = {name: f"musculo/{name}-v0" for name in TASKS}

for _name, _id in IDS.items():
    if _id not in gymnasium.registry:
        gymnasium.register(
            id=_id,
            entry_point="musculo.envs.env:MusculoEnv",
            vector_entry_point="musculo.envs.vector:MusculoVectorEnv",
            kwargs={"task": _name},
        )
