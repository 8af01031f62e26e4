"""What is simulated: one :class:`Plant` value, built and checked once.

A plant is the built-in arm (the compiled model of :mod:`musculo.physics`)
or a MuJoCo model: the scenario's arm exported to MJCF, or a user's model
file with its end point, its tolerances and options. Every function that
runs, analyses or sweeps takes one (``plant=``): :func:`musculo.simulate`,
:func:`musculo.simulate_many`, :func:`musculo.equilibrium`,
:func:`musculo.stability`, :func:`musculo.tune`, :func:`musculo.run_atlas`,
the sweeps, the field's maps. A user's model is read and checked when the
value is made, and never again; the value pickles with the compiled model in
it, so a dask worker that never saw the file can run it.

>>> from musculo import Plant
>>> Plant.builtin().summary()
'the built-in arm'
>>> Plant.of("builtin") == Plant.builtin()
True
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import PlantError
from ..mujoco.model_checks import DEFAULT_AXIS_TOLERANCE

__all__ = ["KINDS", "Plant"]

#: The kinds of plant.
KINDS = ("builtin", "mujoco")


@dataclass(frozen=True)
class Plant:
    """What a run simulates. Build it with :meth:`builtin`, :meth:`mujoco` or :meth:`of`.

    Attributes
    ----------
    kind : {"builtin", "mujoco"}
        The built-in compiled arm, or MuJoCo stepping a model.
    model : str or None
        With ``kind="mujoco"``: a user's MJCF file; None, the scenario's own
        arm exported to MJCF (:func:`musculo.mujoco.mjcf.export_mjcf`).
    end_site : str or None
        A user model's end-point site (default ``tip``, else ``end_point``).
    allow_horizontal : bool
        Run a user model whose gravity is not in its plane of motion.
    axis_tolerance : float
        Largest angle between a user model's hinge axes, deg.
    end_offset : (3,) floats or None
        A user model's end point in the frame of its elbow's body, m.
    model_options : bool
        Keep a user model's timestep and integrator.
    hold : tuple of str, dict, "off-chain" or None
        Joints of a chain model to fix (:class:`~musculo.mujoco.chain_model.ChainModel`).
    source : object
        What the lower layers run: None for the built-in arm, else the
        loaded :class:`~musculo.mujoco.plant.MujocoSource` (not compared).
    chain : ChainModel or None
        A model that is not a planar two-hinge arm, read as a chain of any
        number of joints (SPEC sec. 13): it runs chain scenarios
        (:func:`musculo.simulate_chain`); the planar functions refuse it,
        saying why it is not planar.
    """

    kind: str = "builtin"
    model: str | None = None
    end_site: str | None = None
    allow_horizontal: bool = False
    axis_tolerance: float = DEFAULT_AXIS_TOLERANCE
    end_offset: tuple[float, float, float] | None = None
    model_options: bool = False
    source: Any = field(default=None, compare=False, repr=False)
    hold: Any = None
    chain: Any = field(default=None, compare=False, repr=False)

    def __post_init__(self):
        if not isinstance(self.kind, str) or self.kind not in KINDS:
            raise PlantError(f"must be 'builtin' or 'mujoco', got {self.kind!r}", field="plant")
        model = self.model
        if model is not None:
            if not isinstance(model, (str, Path)):
                raise PlantError(
                    f"expected a path to an MJCF file, got {type(model).__name__}", field="model"
                )
            object.__setattr__(self, "model", str(model))
        if self.end_site is not None and not isinstance(self.end_site, str):
            raise PlantError(f"expected a site's name, got {type(self.end_site).__name__}", field="end_site")
        for name in ("allow_horizontal", "model_options"):
            if not isinstance(getattr(self, name), bool):
                raise PlantError(f"expected true or false, got {getattr(self, name)!r}", field=name)
        tol = self.axis_tolerance
        if isinstance(tol, bool) or not isinstance(tol, (int, float)) or not math.isfinite(tol):
            raise PlantError(f"expected a number of degrees, got {tol!r}", field="axis_tolerance")
        object.__setattr__(self, "axis_tolerance", float(tol))
        if self.end_offset is not None:
            object.__setattr__(self, "end_offset", _offset(self.end_offset))
        user = [
            name
            for name, value, default in (
                ("end_site", self.end_site, None),
                ("allow_horizontal", self.allow_horizontal, False),
                ("axis_tolerance", self.axis_tolerance, DEFAULT_AXIS_TOLERANCE),
                ("end_offset", self.end_offset, None),
                ("model_options", self.model_options, False),
            )
            if value != default
        ]
        if self.kind == "builtin":
            if self.model is not None:
                raise PlantError("a model file is run by the MuJoCo plant (Plant.mujoco)", field="model")
            if user or self.hold is not None:
                raise PlantError(
                    "only with a user's MuJoCo model (Plant.mujoco(model, ...))",
                    field=user[0] if user else "hold",
                )
            return
        if self.model is None and (user or self.hold is not None):
            raise PlantError(
                "only with a user's model (Plant.mujoco(model, ...))", field=user[0] if user else "hold"
            )
        if isinstance(self.hold, list):
            object.__setattr__(self, "hold", tuple(self.hold))
        if self.source is None and self.hold is not None:
            self._load_chain(None, user)
        elif self.source is None:
            from ..mujoco.plant import MujocoSource

            try:
                source = MujocoSource.load(
                    self.model,
                    self.end_site,
                    allow_horizontal=self.allow_horizontal,
                    axis_tolerance=self.axis_tolerance,
                    end_offset=self.end_offset,
                    model_options=self.model_options,
                )  # every check of a user's model, once
            except PlantError as planar:
                if self.model is None or not self._load_chain(planar, user):
                    raise
                return
            object.__setattr__(self, "source", source)
            if self.model is not None and self.end_site is None and self.end_offset is None:
                object.__setattr__(self, "end_site", source.end_site)

    def _load_chain(self, planar: PlantError | None, user) -> bool:
        """Read the model as a chain; False (nothing changed) when it is not one either."""
        from ..mujoco.chain_model import ChainModel

        planar_only = [name for name in user if name != "end_site"]
        if planar is not None and planar_only:
            return False  # options of the planar reading: its refusal is the one to say
        try:
            chain = ChainModel.load(self.model, self.end_site, hold=self.hold)
        except PlantError as exc:
            if planar is None:
                raise
            if exc.field == "end_site" or exc.problem in str(planar):
                return False  # the same refusal (no end point, a file MuJoCo cannot load): said once
            raise PlantError(f"{planar}; read as a chain: {exc}", field="plant") from None
        if planar_only:
            raise PlantError(
                f"only for a planar two-hinge model; {Path(self.model).name} is a chain of {chain.n} "
                "independent joints",
                field=planar_only[0],
            )
        why = "" if planar is None else f"{planar}; "
        object.__setattr__(self, "chain", chain)
        object.__setattr__(self, "source", ChainSource(why, chain))
        if self.end_site is None:
            object.__setattr__(self, "end_site", chain.end_site)
        return True

    @property
    def is_chain(self) -> bool:
        """True for a model read as a chain of any joints (it runs chain scenarios)."""
        return self.chain is not None

    @classmethod
    def builtin(cls) -> Plant:
        """The built-in compiled arm."""
        return cls()

    @classmethod
    def mujoco(
        cls,
        model: str | Path | None = None,
        *,
        end_site: str | None = None,
        allow_horizontal: bool = False,
        axis_tolerance: float = DEFAULT_AXIS_TOLERANCE,
        end_offset=None,
        model_options: bool = False,
        hold=None,
    ) -> Plant:
        """MuJoCo as the plant: a user's ``model`` file (read and checked now), or the exported arm.

        A model that is not a planar two-hinge arm is read as a chain of
        any number of joints (:attr:`chain`); ``hold`` (joint names, a dict
        of name to angle in rad, or ``"off-chain"``) fixes joints of it.

        Raises
        ------
        PlantError
            For a model musculo cannot drive, naming what is wrong; for a
            setting given without a model.
        """
        return cls(
            "mujoco",
            model,
            end_site,
            allow_horizontal,
            axis_tolerance,
            None if end_offset is None else _offset(end_offset),
            model_options,
            hold=hold,
        )

    @classmethod
    def of(cls, value: Plant | str | None) -> Plant:
        """``value`` as a plant: a Plant as it is, ``"builtin"`` (or None), ``"mujoco"`` (the exported arm).

        A loaded :class:`~musculo.mujoco.plant.MujocoSource` is wrapped as it is.

        Raises
        ------
        PlantError
            For anything else.
        """
        if isinstance(value, Plant):
            return value
        if value is None or value == "builtin":
            return _BUILTIN
        if value == "mujoco":
            return cls("mujoco")
        if isinstance(value, str):
            raise PlantError(f"must be 'builtin' or 'mujoco', got {value!r}", field="plant")
        if getattr(value, "name", None) == "mujoco" and hasattr(value, "prepare"):
            return cls(
                "mujoco",
                value.path,
                value.end_site,
                value.allow_horizontal,
                value.axis_tolerance,
                value.end_offset,
                value.model_options,
                source=value,
            )
        raise PlantError(
            f"expected a Plant, 'builtin' or 'mujoco', got {type(value).__name__}", field="plant"
        )

    @classmethod
    def planar_of(cls, value: Plant | str | None) -> Plant:
        """``value`` as a plant of the planar functions (:meth:`of`); a chain plant is refused, saying why.

        Raises
        ------
        PlantError
            For a chain plant (why its model is not a planar two-hinge arm,
            and what runs it), or for anything :meth:`of` refuses.
        """
        plant = cls.of(value)
        if plant.is_chain:
            raise plant.source.refusal()
        return plant

    @property
    def is_builtin(self) -> bool:
        """True for the built-in compiled arm."""
        return self.kind == "builtin"

    @property
    def own_geometry(self) -> bool:
        """True for a user's model: the scenario's ``arm`` and ``muscles`` are not the plant."""
        return self.model is not None

    def prepare(self, scenario, controller, *, uf=None, theta0=None):
        """Pack one validated run (a pair from :func:`musculo.sim.prepare.resolve`) on this plant.

        ``uf`` (N) and ``theta0`` (rad) replace the run's feed-forward
        tensions and initial posture, as for :func:`musculo.sim.prepare.prepare`.
        """
        if self.source is None:
            from ..sim.prepare import prepare

            return prepare(scenario, controller, uf=uf, theta0=theta0)
        return self.source.prepare(scenario, controller, uf=uf, theta0=theta0)

    def describe(self) -> dict:
        """The columns that tell this plant's runs apart in a results file (none for the built-in arm)."""
        return {} if self.source is None else self.source.describe()

    def label(self) -> tuple[str, ...]:
        """What a default output name adds for this plant: nothing for the built-in arm."""
        if self.is_builtin:
            return ()
        return (self.kind,) if self.model is None else (self.kind, Path(self.model).stem)

    def summary(self) -> str:
        """One line: which plant this is."""
        if self.is_builtin:
            return "the built-in arm"
        if self.model is None:
            return "MuJoCo, the scenario's arm exported to MJCF"
        if self.is_chain:
            return f"MuJoCo, the chain model {self.chain.summary()}"
        if self.end_offset is None:
            end = f"end site {self.end_site!r}"
        else:
            end = f"end offset {list(self.end_offset)} m"
        return f"MuJoCo, the model {self.model} ({end})"


def _offset(value) -> tuple[float, float, float]:
    try:
        out = tuple(float(v) for v in value)
    except (TypeError, ValueError):
        out = ()
    if len(out) != 3 or not all(math.isfinite(v) for v in out):
        raise PlantError(f"expected three finite numbers X, Y, Z in m, got {value!r}", field="end_offset")
    return out  # type: ignore[return-value]


class ChainSource:
    """What a planar function finds in a chain plant's ``source``: every use refuses, saying why.

    Parameters
    ----------
    why : str
        Why the model is not a planar two-hinge arm ("" when it was held).
    chain : ChainModel
    """

    name = "mujoco"
    own_geometry = True

    def __init__(self, why: str, chain):
        self._why = why
        self._chain = chain

    def refusal(self) -> PlantError:
        """The one-line error of a planar function given this chain."""
        return PlantError(
            f"{self._why}the model is a chain ({self._chain.notes[0]}): it runs a chain scenario "
            "(musculo.simulate_chain, musculo run with a [task] of joint names or a 3-D xd)",
            field="plant",
        )

    def __getattr__(self, name):
        if name.startswith("__"):
            raise AttributeError(name)
        raise self.refusal()


_BUILTIN = Plant()
