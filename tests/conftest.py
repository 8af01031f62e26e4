"""Fixtures shared by the whole suite."""

import pytest

import musculo
from musculo.config import REGISTRY


@pytest.fixture(scope="session")
def paper_runs():
    """Every registered scenario with each of its controllers, simulated once per session.

    A dict ``{(scenario, kind): Result}``; tests must not modify the results.
    """
    runs = {}
    for name, factory in REGISTRY.items():
        for kind in factory().controller_kinds:
            runs[name, kind] = musculo.simulate(name, kind)
    return runs


@pytest.fixture(scope="session")
def hill_paper_runs():
    """The runs the claims read with default Hill-type muscles, once per session, per activation mapping.

    ``{mapping: {(scenario, kind): Result}}`` (:func:`musculo.paper.hill_section.hill_runs`); the
    warnings of the delayed-feedback runs, which leave their length ranges, are tested elsewhere.
    """
    import warnings

    from musculo.config.hill import ACTIVATIONS
    from musculo.paper.hill_section import hill_runs

    out = {}
    for mapping in ACTIVATIONS:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", musculo.SetupWarning)
            out[mapping] = hill_runs(mapping)
    return out


def _check_csv(path):
    import csv

    rows = list(csv.reader(path.open(newline="", encoding="utf-8")))
    assert rows, f"{path} is empty"
    width = len(rows[0])
    assert all(len(r) == width for r in rows[1:]), f"{path}: a row does not match the header"
    return rows


@pytest.fixture
def check_whole():
    """``check_whole(folder)``: every file under ``folder`` is whole; returns the files by suffix.

    CSV files parse with every row as wide as the header (a trajectory's
    fields are all numbers); JSON loads; PNG and GIF images open; Markdown is
    UTF-8 text; Parquet tables read. Temporaries left by a killed write must be hidden ``.tmp``
    files (:func:`musculo.files.leftovers`); they are returned under ``"tmp"``.
    """
    import json

    from matplotlib.image import imread
    from PIL import Image

    from musculo.files import leftovers

    def check(folder):
        seen = {}
        for path in sorted(folder.rglob("*")):
            if not path.is_file():
                continue
            if path in leftovers(path.parent):
                seen.setdefault("tmp", []).append(path)
                continue
            assert not path.name.startswith("."), f"stray hidden file {path}"
            kind = path.suffix.lstrip(".")
            seen.setdefault(kind, []).append(path)
            if kind == "csv":
                rows = _check_csv(path)
                if path.name == "trajectory.csv":
                    assert len(rows) > 1 and all(len(r) == 16 for r in rows)
                    [float(v) for r in rows[1:] for v in r]
            elif kind == "json":
                json.loads(path.read_text(encoding="utf-8"))
            elif kind == "png":
                assert imread(path).ndim == 3, path
            elif kind == "gif":
                Image.open(path).load()
            elif kind == "md":
                text = path.read_text(encoding="utf-8")
                assert text.strip(), path
            elif kind == "parquet":
                import pyarrow.parquet as pq

                pq.read_table(path)
            elif kind == "lock":
                pass
            else:
                raise AssertionError(f"unexpected file {path}")
        return seen

    return check
