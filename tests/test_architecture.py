"""Architecture rules, checked on the source: no import cycles, numba only through _jit."""
import ast
import importlib
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _modules() -> dict[str, Path]:
    out = {}
    for base, pkg in ((ROOT / "gainsynth", "gainsynth"), (ROOT / "cli", "gainsynth.cli")):
        for p in base.rglob("*.py"):
            parts = list(p.relative_to(base).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join([pkg, *parts])] = p
    return out


MODULES = _modules()


def _imports(name: str, path: Path) -> set[str]:
    """gainsynth modules imported anywhere in the file (inside functions too).

    ``from pkg import sub`` depends on the submodule ``pkg.sub`` when there is one, and on
    the package's ``__init__`` only for a name defined there; ``import a.b`` depends on
    ``a.b``.  (Python runs a package's ``__init__`` before any of its submodules, but that
    is a cycle only when the ``__init__`` needs a name from the importer, which then shows
    as an edge of its own.)
    """
    tree = ast.parse(path.read_text(encoding="utf-8"))
    pkg = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join(pkg.split(".")[: len(pkg.split(".")) - node.level + 1] + ([base] if base else []))
            names = [f"{base}.{a.name}" if f"{base}.{a.name}" in MODULES else base for a in node.names]
        else:
            continue
        found |= {n for n in names if n in MODULES}
    return found - {name}


def test_no_import_cycles_between_modules():
    """No exemptions: a module importing its own package's ``__init__`` counts like any other edge."""
    graph = {n: _imports(n, p) for n, p in MODULES.items()}
    state: dict[str, int] = {}

    def visit(n, path):
        if state.get(n) == 1:
            raise AssertionError("import cycle: " + " -> ".join(path + [n]))
        if state.get(n) == 2:
            return
        state[n] = 1
        for m in sorted(graph[n]):
            visit(m, path + [n])
        state[n] = 2

    for n in sorted(graph):
        visit(n, [])


def test_numba_is_compiled_only_through_gainsynth_jit():
    offenders = []
    for name, path in MODULES.items():
        if name == "gainsynth._jit":
            continue
        text = path.read_text(encoding="utf-8")
        for needle in ("numba.njit", "from numba import njit", "@jit(", "numba.jit("):
            if needle in text:
                offenders.append(f"{path.relative_to(ROOT)}: {needle}")
    assert offenders == []


def test_verification_imports_no_solver():
    """The exact re-checks (and certificate files) never import a solver, even lazily."""
    for name in ("gainsynth.verify", "gainsynth.certfile"):
        tree = ast.parse(MODULES[name].read_text(encoding="utf-8"))
        mods = {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
        mods |= {n.module or "" for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
        assert not {m.split(".")[0] for m in mods} & {"cvxpy", "clarabel", "scs"}, name


def test_only_the_cli_folder_maps_into_the_package():
    """``gainsynth.cli`` is this checkout's ``cli/``; no other top-level folder is part of ``gainsynth``."""
    import gainsynth
    import gainsynth.cli
    if Path(gainsynth.__file__).resolve().parent == ROOT / "gainsynth":    # imported from this checkout
        assert Path(gainsynth.cli.__file__).resolve() == ROOT / "cli" / "__init__.py"
    for name in ("tests", "benchmarks", "build", "scripts", "examples"):
        with pytest.raises(ModuleNotFoundError):
            importlib.import_module(f"gainsynth.{name}")


#: Names of certificate families and of the ellipsoid family's Lyapunov forms.
_FAMILY_AND_FORM_NAMES = ("ellipsoid", "finite-time", "finite_time", "prop1",
                          "3-state", "energy", "2-state", "gsta", "gsta-curve", "region")
_NAME = "|".join(re.escape(n) for n in _FAMILY_AND_FORM_NAMES)
#: ``x == "gsta"``, ``"prop1" != x``, ``x in ("ellipsoid", ...)``, ``x not in {"region"}``,
#: ``x.startswith("gsta")``, ``case "energy":``, ``"ellipsoid" in results``, ``results.get("prop1")``.
_NAME_COMPARISON = re.compile(
    rf"""(?:[=!]=\s*['"](?:{_NAME})['"])"""
    rf"""|(?:['"](?:{_NAME})['"]\s*[=!]=)"""
    rf"""|(?:\bin\s*[\(\[\{{][^\)\]\}}]*['"](?:{_NAME})['"])"""
    rf"""|(?:\.(?:starts|ends)with\(\s*['"](?:{_NAME})['"])"""
    rf"""|(?:['"](?:{_NAME})['"]\s+(?:not\s+)?in\b)"""
    rf"""|(?:\.get\(\s*['"](?:{_NAME})['"])"""
    rf"""|(?:^\s*case\s+['"](?:{_NAME})['"])""", re.MULTILINE)


def _name_comparisons(text: str) -> list[str]:
    return [m.group(0) for m in _NAME_COMPARISON.finditer(text)]


def test_name_comparison_pattern_catches_the_usual_spellings():
    caught = ['if name == "ellipsoid":', "x = 'gsta' == form", 'if form in ("3-state", "energy"):',
              'if m not in {"prop1"}:', 'form.startswith("gsta")', '    case "region":',
              'if "ellipsoid" in results:', 'ft = results.get("finite-time")']
    assert all(_name_comparisons(line) for line in caught)
    missed = ['FAMILIES = {"ellipsoid": "x"}', 'help="ellipsoid or all"', 'if name == "ellipsoids":',
              'method: str = "prop1"', 'v.startswith("finite_time settle:")']
    assert not any(_name_comparisons(line) for line in missed)


#: The only modules that may name a family or a form: the registries and the ellipsoid's planning module.
NAMING_MODULES = ("gainsynth.families.registry", "gainsynth.families.ellipsoid.forms.registry",
                  "gainsynth.families.ellipsoid.plan")


def test_no_code_outside_the_registries_and_planning_compares_a_family_or_form_name():
    """Dispatch on a family or form goes through the family (its hooks), the form objects or the registries."""
    offenders = []
    for name, path in MODULES.items():
        if name in NAMING_MODULES:
            continue
        for hit in _name_comparisons(path.read_text(encoding="utf-8")):
            offenders.append(f"{path.relative_to(ROOT)}: {hit}")
    assert offenders == []


#: Most lines a module of gainsynth/ or cli/ may have.
MAX_MODULE_LINES = 500
#: Modules still over the limit, each to be split by job (not by line count).  The list may
#: only shrink: a module under the limit must leave it (the test fails on a stale entry).
OVERSIZED: dict[str, str] = {}


def test_no_module_is_over_the_size_limit():
    sizes = {name: len(path.read_text(encoding="utf-8").splitlines()) for name, path in MODULES.items()}
    over = {name for name, n in sizes.items() if n > MAX_MODULE_LINES}
    assert over - set(OVERSIZED) == set(), {n: sizes[n] for n in over - set(OVERSIZED)}
    assert set(OVERSIZED) - over == set(), "no longer oversized; drop from OVERSIZED"
