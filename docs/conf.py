"""Sphinx configuration of musculo's documentation.

Built with ``python -m sphinx -W -b html docs docs/_build/html``: warnings are
errors, so a broken reference, a docstring that is not valid reStructuredText
or a gallery example that fails stops the build. The site documents the tree
it sits in (``src/`` first on the path), whatever is installed.
"""

from __future__ import annotations

import importlib
import inspect
import os
import re
import shutil
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(HERE / "_ext"))
os.environ.setdefault("MPLBACKEND", "Agg")

import musculo  # noqa: E402

project = "musculo"
author = "musculo's authors"
copyright = "musculo's authors, MIT licence"
release = version = musculo.__version__

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "numpydoc",
    "sphinx_gallery.gen_gallery",
    "musculo_schema",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
# SPEC.md is included by specification.md, not a page of its own
exclude_patterns = ["_build", "SPEC.md", "gallery/README.rst", "**/*.ipynb", "auto_examples/*.py"]
myst_heading_anchors = 3
myst_enable_extensions = ["colon_fence"]

html_theme = "pydata_sphinx_theme"
html_title = "musculo"
html_theme_options = {
    "navigation_with_keys": False,
    "show_toc_level": 2,
    "secondary_sidebar_items": ["page-toc"],
}
html_static_path: list[str] = []
html_show_sourcelink = False

# the API: docstrings are numpydoc; members are listed by the generated pages below
autosummary_generate = True
autosummary_imported_members = True
autodoc_default_options = {"members": False}
autodoc_typehints = "none"
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_validation_checks: set[str] = set()
add_module_names = False

# -- The API reference, written from each package's __all__ -------------------------------

PACKAGES = [
    ("musculo", "The package: scenarios, runs and analyses in one namespace"),
    ("musculo.config", "Scenarios and their records, the scenario file"),
    ("musculo.control", "The feed-forward input and the internal force"),
    ("musculo.run", "simulate() and simulate_many(), the plant"),
    ("musculo.sim", "The compiled loop, results, the controller alone"),
    ("musculo.mujoco", "MuJoCo: export, a user's model"),
    ("musculo.sweep", "Sweeps, results files, the atlas"),
    ("musculo.analysis", "The feed-forward's field, equilibria"),
    ("musculo.figures", "Figures (matplotlib, no pyplot)"),
    ("musculo.envs", "Gymnasium environments"),
]


def public_names(package: str) -> list[str]:
    """A package's public names: its ``__all__``; for one without, its modules' public functions."""
    module = importlib.import_module(package)
    if hasattr(module, "__all__"):
        return [n for n in module.__all__ if not n.startswith("__")]
    names = []
    for info in sorted(Path(module.__file__).parent.glob("[!_]*.py")):
        sub = importlib.import_module(f"{package}.{info.stem}")
        names += [
            f"{info.stem}.{n}"
            for n, obj in vars(sub).items()
            if not n.startswith("_") and inspect.isfunction(obj) and obj.__module__ == sub.__name__
        ]
    return names


def _object(package: str, name: str):
    obj = importlib.import_module(package)
    for part in name.split("."):
        obj = getattr(obj, part)
    return obj


def _kind(package: str, name: str) -> str:
    return "callable" if callable(_object(package, name)) else "data"


def constant_doc(package: str, name: str) -> list[str]:
    """The ``#:`` comment above a constant's assignment, in the package or the module it comes from."""
    from sphinx.pycode import ModuleAnalyzer

    root = Path(importlib.import_module(package).__file__).parent
    top = Path(importlib.import_module("musculo").__file__).parent
    for path in [root / "__init__.py", *sorted(root.glob("*.py")), *sorted(top.rglob("*.py"))]:
        if path.name == "__main__.py":
            continue
        module = ".".join(path.relative_to(top.parent).with_suffix("").parts).removesuffix(".__init__")
        try:
            docs = ModuleAnalyzer.for_module(module).find_attr_docs()
        except Exception:  # a module that cannot be analysed documents nothing here
            continue
        if ("", name) in docs:
            return [line for line in docs["", name] if line.strip()] or [""]
    return [""]


def write_api_pages() -> None:
    """``api/PACKAGE.rst`` for each package: an autosummary of its callables, its constants by name."""
    out = HERE / "api"
    out.mkdir(exist_ok=True)
    shutil.rmtree(out / "generated", ignore_errors=True)  # no stub of a name no longer public
    toc = []
    documented: dict[int, str] = {}  # each object is described once, where it is first listed
    for package, title in PACKAGES:
        names = public_names(package)
        again = [
            n for n in names if _kind(package, n) == "callable" and id(_object(package, n)) in documented
        ]
        names = [n for n in names if n not in again]
        callables = [n for n in names if _kind(package, n) == "callable"]
        documented.update({id(_object(package, n)): f"{package}.{n}" for n in callables})
        data = [n for n in names if _kind(package, n) == "data"]
        head = f"``{package}``"
        lines = [
            f".. Written by docs/conf.py from {package}'s public names; do not edit.",
            "",
            head,
            "=" * len(head),
            "",
            f".. automodule:: {package}",
            "   :no-members:",
            "",
            title + ".",
            "",
        ]
        if callables:
            lines += [".. autosummary::", "   :toctree: generated", "   :nosignatures:", ""]
            lines += [f"   {n}" for n in callables] + [""]
        if again:
            lines += ["Also here, described under the name listed first:", ""]
            lines += [f"- ``{n}``: :obj:`{documented[id(_object(package, n))]}`" for n in again] + [""]
        if data:
            lines += ["Constants", "---------", ""]
            for n in data:
                kind = type(_object(package, n)).__name__
                lines += [f".. py:data:: {package}.{n}", f"   :type: {kind}", ""]
                lines += [f"   {line}" for line in constant_doc(package, n)] + [""]
        page = out / f"{package}.rst"
        text = "\n".join(lines)
        if not page.exists() or page.read_text() != text:
            page.write_text(text)
        toc.append(f"   {package}")
    index = [
        "API reference",
        "=============",
        "",
        "Every public name of each package, as its ``__all__`` lists it. Docstrings cite the",
        'specification as "SPEC sec. N" (:doc:`../specification`).',
        "",
        ".. toctree::",
        "   :maxdepth: 1",
        "",
        *toc,
        "",
    ]
    text = "\n".join(index)
    if not (out / "index.rst").exists() or (out / "index.rst").read_text() != text:
        (out / "index.rst").write_text(text)


write_api_pages()

# -- The gallery ----------------------------------------------------------------------------


from musculo_gallery import FigureScraper  # noqa: E402

sphinx_gallery_conf = {
    "examples_dirs": "gallery",
    "gallery_dirs": "auto_examples",
    "filename_pattern": r"/plot_",
    "image_scrapers": (FigureScraper(),),
    "download_all_examples": False,
    "remove_config_comments": True,
    "abort_on_example_error": True,
    "only_warn_on_example_error": False,
    "within_subsection_order": "FileNameSortKey",
    "show_memory": False,
    "plot_gallery": "True",
}

# -- Docstrings --------------------------------------------------------------------------

_NORM = re.compile(r"(?<![\\`|])\|(?=[^\s|`])([^|`\n]*?[^\s\\|`])\|(?![`|])")


def escape_norms(app, what, name, obj, options, lines):
    """``|x - x_d|`` in a docstring is a norm, not a reStructuredText substitution: escape its bars.

    The docstrings write norms and absolute values as plain text; reStructuredText
    would read ``|...|`` as an undefined substitution and fail the build. Doctest
    lines are left as they are.
    """
    for i, line in enumerate(lines):
        if not line.lstrip().startswith((">>>", "...")):
            lines[i] = _NORM.sub(r"\\|\1\\|", line)


def setup(app):
    app.connect("autodoc-process-docstring", escape_norms, priority=400)


suppress_warnings: list[str] = []
nitpick_ignore: list[tuple[str, str]] = []
