"""The parser of the command line: one-line errors naming the flag, defaults shown, options given.

Every subcommand's parser is a :class:`Parser`; each option is added by
:func:`option` or :func:`switch`, which record its flag (:class:`Options`) so
that an error of the library, raised with the Python parameter's name, is
shown under the flag the user typed. The parser's defaults are None, so
:func:`given` knows which options the user gave; the real defaults are
filled in after parsing.
"""

from __future__ import annotations

import argparse
import math
import re
from collections.abc import Callable
from dataclasses import dataclass, field

from ..config.controller import KINDS
from ..errors import MusculoError

PROG = "musculo"
#: Exit status of ``run --check`` when the run diverged or missed the tolerance,
#: and of an atlas with runs whose chunk failed.
CHECK_FAILED = 1


class UsageError(Exception):
    """A problem with the command's input; the message is shown as is."""


#: Values that start with a minus sign and a digit (``-0.1,0.1``, ``-1..1/3``) are values, not options.
_NEGATIVE_VALUE = re.compile(r"^-\.?\d")


class Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line naming the flag, raised as :class:`UsageError`.

    A value that starts with ``-`` and a digit (``--error-rates -0.1,0.1``)
    is read as the option's value, not as an unknown option.
    """

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = _NEGATIVE_VALUE

    def error(self, message: str):
        text = " ".join(str(message).split())
        if text.startswith("argument "):  # "argument -o/--out: ..." -> "--out: ..."
            name, _, rest = text[len("argument ") :].partition(": ")
            text = f"{name.split('/')[-1]}: {rest}"
        raise UsageError(f"{text} (see {self.prog} --help)")


@dataclass
class Options:
    """What the options of one subcommand are: defaults, and the flag of each destination."""

    defaults: dict = field(default_factory=dict)
    flags: dict = field(default_factory=dict)
    #: errors of a library parameter named otherwise than the flag: {parameter: flag}
    aliases: dict = field(default_factory=dict)

    def flag(self, name: str | None) -> str | None:
        if name is None:
            return None
        return self.aliases.get(name) or self.flags.get(name)


def options(p) -> Options:
    """The :class:`Options` of a subcommand's parser."""
    return p.get_default("options_")


def option(p, *flags: str, default=None, shown: str | None = None, help: str, **kwargs):
    """Add an option; its help ends with its default, which is filled in after parsing.

    The parser's default is None, so the command knows which options were
    given (:func:`given`); ``shown`` is how the help names a default that
    depends on the input (the scenario's first controller, a folder named
    after the scenario).
    """
    if default is not None or shown is not None:
        said = shown if shown is not None else f"{default:g}" if isinstance(default, float) else default
        help = f"{help} (default: {said})"
    action = p.add_argument(*flags, default=None, help=help, **kwargs)
    opts = options(p)
    opts.flags[action.dest] = max(flags, key=len)
    if default is not None:
        opts.defaults[action.dest] = default
    return action


def switch(p, flag: str, *, help: str):
    """A flag that is off unless given."""
    action = p.add_argument(flag, action="store_true", help=help)
    options(p).flags[action.dest] = flag
    return action


def required(p, flag: str, *, help: str, **kwargs):
    """An option the command cannot go without."""
    action = p.add_argument(flag, required=True, help=help, **kwargs)
    options(p).flags[action.dest] = flag
    return action


def given(args: argparse.Namespace, dest: str) -> bool:
    """Whether the user gave the option of ``dest``."""
    return dest in args.given_


def flag_of(args: argparse.Namespace, dest: str) -> str:
    """The flag the user types for ``dest``."""
    return args.options_.flags[dest]


def needs(args: argparse.Namespace, dest: str, *, without: str, because: str = "") -> None:
    """Refuse option ``dest`` when it does nothing: the option ``without`` was not given."""
    if given(args, dest) and not given(args, without):
        raise UsageError(
            f"{flag_of(args, dest)}: does nothing without {flag_of(args, without)}"
            + (f" ({because})" if because else "")
        )


def excludes(args: argparse.Namespace, dest: str, *, other: str, because: str) -> None:
    """Refuse option ``dest`` given together with ``other``, which makes it do nothing."""
    if given(args, dest) and given(args, other):
        raise UsageError(f"{flag_of(args, dest)}: does nothing with {flag_of(args, other)} ({because})")


def command(sub, module):
    """The parser of the subcommand ``module`` describes (``NAME``, ``HELP``, ``DESCRIPTION``).

    Its first argument is SCENARIO unless the module says ``SCENARIO = False``;
    ``module.add(p)`` adds its options, and ``module.execute(args)`` runs it.
    """
    p = sub.add_parser(module.NAME, help=module.HELP, description=module.DESCRIPTION)
    p.set_defaults(options_=Options(), command_=module)  # its execute is looked up when it runs
    if getattr(module, "SCENARIO", True):
        p.add_argument("scenario", metavar="SCENARIO", help="a registered name or a TOML file")
    module.add(p)
    return p


def pick(args: argparse.Namespace, *dests: str) -> dict:
    """The values of ``dests`` as keyword arguments of the library function of the same names."""
    return {dest: getattr(args, dest) for dest in dests}


# --------------------------------------------------------------------------
# values of options, checked as they are parsed (one line naming the flag)
# --------------------------------------------------------------------------


def as_number(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None


def checked(check: Callable, text: str):
    """``check(value)`` of the number ``text`` (``1e4`` is a whole number); its problem names ``text``."""
    try:
        value = int(text)
    except ValueError:
        value = as_number(text)
    try:
        return check(value)
    except MusculoError as exc:
        problem = exc.problem.rsplit(", got ", 1)[0] if ", got " in exc.problem else exc.problem
        raise argparse.ArgumentTypeError(f"{problem}, got {text}") from None


def whole(low: int | None = None, high: int | None = None) -> Callable[[str], int]:
    """A type: a whole number in [low, high]."""
    from ..config.checks import whole as check

    def parse(text: str) -> int:
        return checked(lambda v: check(None, v, low=low, high=high), text)

    parse.__name__ = "whole number"
    return parse


def seed(text: str) -> int:
    from ..config.checks import seed as check

    return checked(lambda v: check(None, v), text)


def number(*, low: float | None = None, high: float | None = None, above: float | None = None):
    """A type: a finite number, >= ``low``, > ``above``, <= ``high``."""

    def parse(text: str) -> float:
        x = as_number(text)
        if not math.isfinite(x):
            raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
        if above is not None and not x > above:
            raise argparse.ArgumentTypeError(f"must be > {above:g}, got {text}")
        if low is not None and not x >= low:
            raise argparse.ArgumentTypeError(f"must be >= {low:g}, got {text}")
        if high is not None and not x <= high:
            raise argparse.ArgumentTypeError(f"must be at most {high:g}, got {text}")
        return x

    parse.__name__ = "number"
    return parse


def numbers(text: str) -> list[float]:
    """A type: numbers separated by commas."""
    values = []
    for part in text.split(","):
        if part.strip():
            x = as_number(part)
            if not math.isfinite(x):
                raise argparse.ArgumentTypeError(f"expected finite numbers separated by commas, got {text!r}")
            values.append(x)
    if not values:
        raise argparse.ArgumentTypeError(f"expected numbers separated by commas, got {text!r}")
    return values


def kind(text: str) -> str:
    if text not in KINDS:
        raise argparse.ArgumentTypeError(f"unknown kind {text!r}; kinds: {', '.join(KINDS)}")
    return text


def kinds(text: str) -> list[str]:
    found = [kind(k.strip()) for k in text.split(",") if k.strip()]
    if not found:
        raise argparse.ArgumentTypeError(f"expected controller kinds separated by commas, got {text!r}")
    return found
