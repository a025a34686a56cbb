"""Sphinx configuration of the tacitarm documentation.

Build: ``.venv/bin/sphinx-build -W --keep-going -n -b html docs docs/_build/html``.

The API reference is written from the code when the build starts
(:func:`write_api`): every name in ``tacitarm.__all__`` and in the
``__all__`` of each public subpackage and its public modules gets a page or
an entry, into ``docs/generated/`` (not tracked). Every number on the guide
pages comes from a directive of ``_ext/tacitarm_docs.py`` or from a gallery
example, run while the docs build.
"""

from __future__ import annotations

import importlib
import inspect
import os
import pkgutil
import sys
import types
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "_ext"))
os.environ.setdefault("MPLBACKEND", "agg")

import tacitarm  # noqa: E402

project = "tacitarm"
author = "tacitarm developers"
copyright = "tacitarm developers, MIT licence"
release = tacitarm.__version__
version = ".".join(release.split(".")[:2])

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "numpydoc",
    "sphinx_gallery.gen_gallery",
    "tacitarm_docs",
]

templates_path = ["_templates"]
exclude_patterns = ["_build", "auto_examples/*.ipynb", "auto_examples/*.py", "**/*.zip"]
html_theme = "alabaster"
html_static_path = ["_static"]
html_css_files = ["tacitarm.css"]
html_title = f"tacitarm {release}"
html_theme_options = {
    "description": "Tacit learning for redundant multijoint arms",
    "fixed_sidebar": True,
    "page_width": "1180px",
    "sidebar_width": "230px",
    "show_relbars": True,
}
html_sidebars = {"**": ["about.html", "navigation.html", "relations.html", "searchbox.html"]}
html_show_sourcelink = False

# --- autodoc, autosummary, numpydoc ---------------------------------------------------
autosummary_generate = True
autosummary_imported_members = True
autodoc_typehints = "none"  # numpydoc's Parameters give the types and units
autodoc_member_order = "bysource"
autodoc_default_options = {"members": True, "show-inheritance": False}
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_attributes_as_param_list = True
numpydoc_xref_param_type = False

# --- nitpicky: cross-references into the package must resolve -------------------------
# names outside tacitarm (no intersphinx: the build reaches no network)
nitpick_ignore_regex = [
    (r"py:.*", r"(numpy|np|pandas|pd|matplotlib|mpl|numba|casadi|mujoco|dask|distributed)(\..*)?"),
    (r"py:.*", r"(pyarrow|SALib|scipy|tqdm|typing|collections|os|pathlib|json|concurrent)(\..*)?"),
    (r"py:.*", r"(tomllib|dataclasses|threading|logging|importlib|subprocess|signal|abc)(\..*)?"),
    (r"py:.*", r"(int|float|str|bool|dict|list|tuple|bytes|object|callable|None)"),
    (r"py:.*", r"(ValueError|TypeError|RuntimeError|KeyError|OSError|Exception|Warning)"),
    (r"py:.*", r"(UserWarning|KeyboardInterrupt|BrokenPipeError|ImportError)"),
]

# --- the gallery ----------------------------------------------------------------------
sphinx_gallery_conf = {
    "examples_dirs": ["../examples/gallery"],
    "gallery_dirs": ["auto_examples"],
    "filename_pattern": r"/plot_",
    "within_subsection_order": "tacitarm_docs.GalleryOrder",
    "abort_on_example_error": True,
    "download_all_examples": False,
    "remove_config_comments": True,
    "reset_modules": ("matplotlib",),
    "matplotlib_animations": False,
    "show_memory": False,
    "min_reported_time": 0,
    "capture_repr": (),
    "image_scrapers": ("matplotlib",),
}

# --- linkcheck: internal links only ---------------------------------------------------
linkcheck_ignore = [r"https?://.*", r"mailto:.*"]
linkcheck_anchors = False


# --- the API pages, written from the code ---------------------------------------------
#: The public subpackages documented besides the top-level namespace.
SUBPACKAGES = (
    "tacitarm.kernel",
    "tacitarm.paper",
    "tacitarm.spec",
    "tacitarm.sweeps",
    "tacitarm.metrics",
    "tacitarm.analysis",
    "tacitarm.optimal",
    "tacitarm.plots",
    "tacitarm.experiments",
    "tacitarm.reporting",
    "tacitarm.envs",
)

#: Headings for the top-level names, by the subpackage that defines them.
GROUPS = {
    "arm": "The arm",
    "controllers": "Controllers",
    "tasks": "Tasks",
    "engines": "Engines and force fields",
    "kernel": "The kernel contract",
    "simulation": "Simulation",
    "result": "Results",
    "metrics": "Metrics",
    "spec": "Run descriptions and experiment files",
    "paper": "The paper's setup",
    "_registry": "Registries and parameters",
    "_validation": "Errors and warnings",
    "_version": "Version",
}


def _is_routine_or_class(obj) -> bool:
    return inspect.isclass(obj) or inspect.isroutine(obj)


def _public_names(mod: types.ModuleType) -> list[str]:
    names = getattr(mod, "__all__", None)
    if names is not None:
        return list(names)
    out = []
    for name, obj in vars(mod).items():
        if name.startswith("_") or isinstance(obj, types.ModuleType):
            continue
        if _is_routine_or_class(obj) and getattr(obj, "__module__", "") == mod.__name__:
            out.append(name)
    return sorted(out)


def _attr_doc(obj, name: str, modules) -> str:
    """The ``#:`` comment of a data object, from the first module that defines one."""
    from sphinx.pycode import ModuleAnalyzer

    for modname in modules:
        mod = sys.modules.get(modname)
        if mod is None or getattr(mod, name, None) is not obj:
            continue
        try:
            docs = ModuleAnalyzer.for_module(modname).find_attr_docs()
        except Exception:  # a compiled or generated module: no source to read
            continue
        doc = docs.get(("", name))
        if doc:
            return "\n".join(doc).strip()
    return ""


def _data_entry(fullname: str, obj, doc: str) -> list[str]:
    value = repr(obj)
    if len(value) > 70 or "\n" in value:
        value = f"{type(obj).__module__}.{type(obj).__qualname__} object"
        value = value.replace("builtins.", "")
    lines = [f".. py:data:: {fullname}", f"   :value: {value}", ""]
    for line in (doc or "(no description)").splitlines():
        lines.append(f"   {line}" if line else "")
    return [*lines, ""]


def _modules_of(pkg: types.ModuleType) -> list[str]:
    """The public submodules of a package, recursively, in name order."""
    if not hasattr(pkg, "__path__"):
        return []
    out = []
    for info in pkgutil.walk_packages(pkg.__path__, pkg.__name__ + "."):
        if any(part.startswith("_") for part in info.name.split(".")):
            continue
        out.append(info.name)
    return sorted(out)


def _section(title: str, char: str) -> list[str]:
    return [title, char * len(title), ""]


def _module_page(
    modname: str, names: list[str], documented: dict[int, str], all_mods: list[str]
) -> list[str]:
    """The rst of one module's page: its docstring, its names, its submodules."""
    mod = importlib.import_module(modname)
    out = [*_section(f"``{modname}``", "="), f".. automodule:: {modname}", "   :no-members:", ""]
    out += [f".. currentmodule:: {modname}", ""]
    own, also, data = [], [], []
    for name in names:
        obj = getattr(mod, name)
        if isinstance(obj, types.ModuleType):
            continue  # listed with the submodules
        if _is_routine_or_class(obj):
            if id(obj) in documented:
                also.append(documented[id(obj)])
            else:
                documented[id(obj)] = f"{modname}.{name}"
                own.append(name)
        else:
            data.append(name)
    if own:
        out += [".. autosummary::", "   :toctree: .", "   :nosignatures:", ""]
        out += [f"   {n}" for n in own] + [""]
    if data:
        out += _section("Constants", "-")
        for name in data:
            obj = getattr(mod, name)
            doc = _attr_doc(obj, name, [modname, *all_mods])
            out += _data_entry(name, obj, doc)
    if also:
        out += _section("Documented elsewhere", "-")
        out += ["Also in this module's public names:", ""]
        out += [f"* :obj:`{full}`" for full in also] + [""]
    return out


def _resolves(dotted: str) -> bool:
    """Whether ``a.b.c`` names a module, or an attribute of the longest module prefix."""
    parts = dotted.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj: object = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        for name in parts[i:]:
            if not hasattr(obj, name):
                return False
            obj = getattr(obj, name)
        return True
    return False


def remove_stale(gen: Path) -> None:
    """Delete generated pages of names the package no longer has (a module moved).

    Pages are kept between builds so that unchanged ones stay fresh; one left
    behind by a module that moved would otherwise be built, and fail, every time.
    """
    for page in gen.glob("*.rst"):
        name = page.stem.removeprefix("api-")
        if name.startswith("tacitarm") and not _resolves(name):
            page.unlink()


def write_api(srcdir: Path) -> None:
    """Write ``generated/api-*.rst``: the pages of the API reference, from ``__all__``."""
    gen = srcdir / "generated"
    gen.mkdir(exist_ok=True)
    remove_stale(gen)
    import tacitarm_docs

    documented = tacitarm_docs.DOCUMENTED
    documented.clear()
    all_mods = ["tacitarm"]
    for pkg in SUBPACKAGES:
        all_mods += [pkg, *_modules_of(importlib.import_module(pkg))]
    for name in ("arm", "controllers", "tasks", "engines", "engines.fields"):
        all_mods.append(f"tacitarm.{name}")
    all_mods += ["tacitarm.simulation", "tacitarm.result", "tacitarm.paper.setup"]

    # the top-level namespace, grouped by the floor that defines each name
    lines = [*_section("The ``tacitarm`` namespace", "=")]
    lines += [".. automodule:: tacitarm", "   :no-members:", "", ".. currentmodule:: tacitarm", ""]
    groups: dict[str, list[str]] = {}
    data: list[str] = []
    for name in tacitarm.__all__:
        obj = getattr(tacitarm, name)
        if not _is_routine_or_class(obj):
            data.append(name)
            continue
        floor = obj.__module__.split(".")[1] if "." in obj.__module__ else "_version"
        groups.setdefault(floor, []).append(name)
    for floor, title in GROUPS.items():
        if floor not in groups:
            continue
        lines += _section(title, "-")
        lines += [".. autosummary::", "   :toctree: .", "   :nosignatures:", ""]
        for name in groups.pop(floor):
            documented[id(getattr(tacitarm, name))] = f"tacitarm.{name}"
            lines.append(f"   {name}")
        lines.append("")
    if groups:
        raise RuntimeError(f"docs/conf.py: GROUPS has no heading for {sorted(groups)}")
    lines += _section("Registries and constants", "-")
    for name in data:
        obj = getattr(tacitarm, name)
        lines += _data_entry(name, obj, _attr_doc(obj, name, all_mods))
    _write(gen / "api-tacitarm.rst", lines)

    # the subpackages and their public modules
    toc = []
    for pkg in SUBPACKAGES:
        mod = importlib.import_module(pkg)
        page = _module_page(pkg, _public_names(mod), documented, all_mods)
        subs = _modules_of(mod)
        if subs:
            page += _section("Modules", "-")
            page += [".. toctree::", "   :maxdepth: 1", ""]
            page += [f"   api-{s}" for s in subs] + [""]
            for sub in subs:
                submod = importlib.import_module(sub)
                sub_page = _module_page(sub, _public_names(submod), documented, all_mods)
                _write(gen / f"api-{sub}.rst", sub_page)
        _write(gen / f"api-{pkg}.rst", page)
        toc.append(f"api-{pkg}")


def _write(path: Path, lines: list[str]) -> None:
    text = "\n".join(lines).rstrip() + "\n"
    if not path.exists() or path.read_text() != text:  # unchanged pages stay fresh
        path.write_text(text)


write_api(HERE)
