"""The errors musculo raises for input it cannot use: one base, each naming its field.

Every error of the user's making is a :class:`MusculoError` (a
``ValueError``), so a caller, and the command line, catch one type. Each
carries ``field``, the dotted name of the offending input as the user wrote
it (``"controller.delay"``, ``"muscles.sites[2].origin"``, ``"--grid"``), or
``None`` where no single field is to blame; the message is rendered as
``field: problem``. A layer that knows the field under another name (the
schema knows ``[controllers.proposed]`` where the record says
``controller``) re-raises with :meth:`MusculoError.at`, which keeps the
problem and swaps the field: no message is rewritten.
"""

from __future__ import annotations

__all__ = [
    "GeometryError",
    "MusculoError",
    "MusculoWarning",
    "ParameterError",
    "PlantError",
    "ResultsFileError",
    "ScenarioError",
    "SetupNote",
    "SetupWarning",
    "TuningError",
]


class MusculoError(ValueError):
    """Input musculo cannot use; ``field`` names it, ``problem`` says what is wrong.

    Parameters
    ----------
    problem : str
        What is wrong, without the field's name.
    field : str, optional
        The dotted name of the offending input.
    """

    def __init__(self, problem: str, *, field: str | None = None):
        self.problem = str(problem)
        self.field = field
        super().__init__(f"{field}: {self.problem}" if field else self.problem)

    def at(self, field: str | None) -> MusculoError:
        """The same problem, reported under another field name (same class)."""
        err = type(self)(self.problem, field=field)
        err.__cause__ = self.__cause__
        return err

    def __reduce__(self):  # picklable across processes (dask workers)
        return _rebuild, (type(self), self.problem, self.field)


def _rebuild(cls, problem, field):
    return cls(problem, field=field)


class ParameterError(MusculoError):
    """A parameter has a value the model cannot use (a wrong type, shape, sign).

    Parameters
    ----------
    problem, field : str
        As for :class:`MusculoError`: what is wrong, and the offending input.
    """


class GeometryError(MusculoError):
    """A posture or target the model cannot use (out of reach, singular).

    Parameters
    ----------
    problem, field : str
        As for :class:`MusculoError`: what is wrong, and the offending input.
    """


class ScenarioError(MusculoError):
    """A scenario or configuration file is invalid (an unknown key, a bad table).

    Parameters
    ----------
    problem, field : str
        As for :class:`MusculoError`: what is wrong, and the offending input.
    """


class PlantError(MusculoError):
    """A plant cannot run: a MuJoCo model that is not a planar two-link arm, a missing extra.

    Parameters
    ----------
    problem, field : str
        As for :class:`MusculoError`: what is wrong, and the offending input.
    """


class ResultsFileError(MusculoError):
    """A results file cannot be used: written by another sweep, in use, damaged.

    Parameters
    ----------
    problem, field : str
        As for :class:`MusculoError`: what is wrong, and the offending input.
    """


class TuningError(MusculoError):
    """A tuning found no gains in its search box that meet its criteria within its budget.

    ``field`` names the criterion that could not be met (``"settling_time"``,
    or ``"match"`` when the controller to match never settles).

    Parameters
    ----------
    problem, field : str
        As for :class:`MusculoError`: what is wrong, and the offending input.
    """


class MusculoWarning(UserWarning):
    """A set-up musculo runs but doubts; ``field`` names the input, as for the errors.

    The command line prints each as one line ``musculo: warning: field: problem``.

    Parameters
    ----------
    problem, field : str
        As for :class:`MusculoError`: what is wrong, and the offending input.
    """

    def __init__(self, problem: str, *, field: str | None = None):
        self.problem = str(problem)
        self.field = field
        super().__init__(f"{field}: {self.problem}" if field else self.problem)


class SetupWarning(MusculoWarning):
    """A set-up that cannot do what it is meant to (a tension limit below what holding the target needs).

    Parameters
    ----------
    problem, field : str
        As for :class:`MusculoError`: what is wrong, and the offending input.
    """


class SetupNote(MusculoWarning):
    """What musculo did with a set-up that the user should know, though nothing is wrong.

    A user's MuJoCo model: its timestep and integrator replaced, a length
    range computed, the masses the controller believes, the internal force
    chosen. The command line prints each as one line ``musculo: note: ...``.

    Parameters
    ----------
    problem, field : str
        As for :class:`MusculoError`: what is wrong, and the offending input.
    """
