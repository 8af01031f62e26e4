"""The reproduction's atlas section: how large may the swing-up's estimation errors be?

:func:`atlas_section` runs a modest atlas (:mod:`musculo.sweep.atlas`) of the
swing-up with both paper controllers: every estimated mass and centre of
mass drawn within e of the truth, e from 0 to 50 %. The runs last 30 s,
as the README's robustness sweeps: with its weak integral gain the
proposed controller needs longer than the paper's 10 s to come within the
5 mm tolerance even with an exact estimate. It writes ``atlas-swing-up/``
(``runs.parquet``, ``summary.csv``) and ``atlas-swing-up.png``; a second
reproduction into the same folder reuses the finished runs.
"""

from __future__ import annotations

import importlib.util
import shutil
from collections.abc import Callable, Mapping
from pathlib import Path

from ..config.load import load_scenario
from ..errors import ResultsFileError
from ..sim.result import Result
from ..sweep.atlas import SUCCESS_LEVEL, run_atlas
from ..sweep.progress import StderrProgress

__all__ = ["ATLAS", "atlas_section", "lanes_compiled"]

#: The atlas of the reproduction (the README quotes its permissible rates).
ATLAS = {
    "scenario": "swing-up",
    "duration": 30.0,
    "error_rates": (0.0, 0.05, 0.1, 0.2, 0.3, 0.4, 0.5),
    "samples": 40,
    "seed": 0,
    "controllers": ("proposed", "feedforward"),
    "tolerance": 0.005,
}


def lanes_compiled() -> bool:
    """Whether numba's cache holds the lane kernel of ideal muscles, which the atlas's runs then take.

    Where numba's cache cannot be read so (:func:`musculo._jit.cached_signatures`),
    the answer is False and the runs go one by one (the same rows).
    """
    from .._jit import cached_signatures
    from ..sim.batch import lane_kernel

    return any("IdealMuscles(" in sig for sig in cached_signatures(lane_kernel()))


def atlas_section(
    out: Path, results: Mapping[tuple[str, str], Result], say: Callable[[str], None]
) -> list[str]:
    """Run the swing-up atlas into ``out``; the report.md lines of its section.

    Without pyarrow (the atlas's table is Parquet) the section says so and
    runs nothing: the paper's reproduction does not need it.
    """
    if importlib.util.find_spec("pyarrow") is None:
        say('atlas not run: it writes Parquet, which needs pyarrow (pip install "musculo[parquet]")')
        return [
            "## Beyond the paper: permissible estimation errors (atlas)",
            "",
            "Not run: the atlas writes its table as Parquet, which needs pyarrow "
            '(`pip install "musculo[parquet]"`, then `musculo reproduce` again).',
        ]
    a = ATLAS
    scenario = load_scenario(a["scenario"]).with_overrides({"task.duration": a["duration"]})
    folder = out / "atlas-swing-up"
    rows = len(a["error_rates"]) * a["samples"] * len(a["controllers"])
    say(
        f"atlas swing-up: {rows} rows ({len(a['error_rates'])} error rates x {a['samples']} draws x "
        f"{len(a['controllers'])} controllers, {a['duration']:g} s each; each distinct set-up runs once)"
    )

    def run():
        return run_atlas(
            scenario,
            error_rates=a["error_rates"],
            samples=a["samples"],
            seed=a["seed"],
            controllers=a["controllers"],
            tolerance=a["tolerance"],
            out=folder,
            progress=StderrProgress("atlas swing-up", say=say),
            # the same rows either way; compiling the lanes (~30 s of CPU) would
            # cost a cold reproduction more than they save on this small atlas
            lanes=lanes_compiled(),
        )

    try:
        atlas = run()
    except ResultsFileError as exc:
        if "other settings" not in str(exc):
            raise
        # an atlas of an older reproduction: the reproduction's files are overwritten
        shutil.rmtree(folder)
        atlas = run()
    figure = "atlas-swing-up.png"
    atlas.plot(path=out / figure, title="swing-up, 30 s: success against estimation error")
    say(f"atlas swing-up: {len(atlas.rows)} rows from {atlas.runs} distinct runs, figure {figure}")
    rates = [f"{100 * e:g} %" for e in a["error_rates"]]
    lines = [
        "## Beyond the paper: permissible estimation errors (atlas)",
        "",
        f"The swing-up, run for {a['duration']:g} s, with every estimated link mass and centre of mass "
        f"drawn as the true value times (1 + u), u uniform in [-e, e] ({a['samples']} draws per rate, "
        f"seed {a['seed']}, the same draws for both controllers). A run succeeds when it does not "
        f"diverge and its steady-state error (mean over the last second) is under "
        f"{1e3 * a['tolerance']:g} mm; the permissible error rate is the largest e up to which every "
        f"rate has at least {100 * SUCCESS_LEVEL:g} % success. Every run is in "
        "`atlas-swing-up/runs.parquet`, the rates in `atlas-swing-up/summary.csv`; "
        "`musculo atlas` runs larger ones.",
        "",
        "| controller | " + " | ".join(rates) + " | permissible |",
        "|---|" + "---|" * (len(rates) + 1),
    ]
    for (kind, delay), best in atlas.permissible.items():
        cells = [
            f"{100 * s['success_rate']:.0f} %"
            for s in atlas.table
            if s["line"] == "rate" and s["controller"] == kind and s["delay"] == delay
        ]
        said = "none" if best is None else f"{100 * best:g} %"
        lines.append(f"| {kind} (T = {delay:g} s) | " + " | ".join(cells) + f" | **{said}** |")
    lines += ["", f"![success rate against estimation error, swing-up]({figure})", ""]
    return lines
