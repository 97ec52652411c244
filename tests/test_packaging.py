"""Packaging: every package is installed, the CLI maps from cli/, no stale data entries."""
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())


def _source_packages() -> set[str]:
    pkgs = {".".join(p.parent.relative_to(ROOT).parts) for p in (ROOT / "gainsynth").rglob("__init__.py")}
    return pkgs | {"gainsynth.cli"}


def test_every_package_is_listed_for_installation():
    listed = set(PYPROJECT["tool"]["setuptools"]["packages"])
    assert listed == _source_packages()


def test_cli_maps_from_the_top_level_folder():
    assert PYPROJECT["tool"]["setuptools"]["package-dir"] == {"gainsynth.cli": "cli"}
    assert (ROOT / "cli" / "__init__.py").is_file() and not (ROOT / "gainsynth" / "cli").exists()
    assert PYPROJECT["project"]["scripts"]["gainsynth"] == "gainsynth.cli:main"


def test_package_data_points_at_files_that_exist():
    for pkg, patterns in PYPROJECT["tool"]["setuptools"].get("package-data", {}).items():
        folder = ROOT.joinpath(*pkg.split("."))
        for pattern in patterns:
            assert list(folder.glob(pattern)), f"{pkg}: {pattern} matches nothing"


def test_numba_never_caches_inside_the_package(monkeypatch, tmp_path):
    """Leftover numba cache files inside site-packages turn a reinstall into a broken namespace package."""
    import numba.core.config as cfg

    import gainsynth._jit as jit
    from gainsynth._paths import cache_dir
    monkeypatch.setenv("GAINSYNTH_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(cfg, "CACHE_DIR", "")
    assert jit._configure() is True and cfg.CACHE_DIR == str(tmp_path / "numba")
    assert not Path(cfg.CACHE_DIR).resolve().is_relative_to((ROOT / "gainsynth").resolve())
    monkeypatch.setenv("GAINSYNTH_CACHE_DIR", "off")
    monkeypatch.setattr(cfg, "CACHE_DIR", "")
    assert cache_dir() is None and jit._configure() is False
