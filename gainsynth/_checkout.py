"""Map ``gainsynth.cli`` to a source checkout's top-level ``cli/`` folder, and nothing else.

Installed, ``gainsynth/cli`` is a real subpackage (pyproject's ``package-dir``).  Imported
from a checkout (``PYTHONPATH=.``, a git worktree, tests run against the source tree), the
package is the folder ``gainsynth/``, which has no ``cli/``; and an editable install made
from *another* checkout would otherwise answer ``gainsynth.cli`` with that checkout's code.
:func:`install` puts one finder first on :data:`sys.meta_path` that answers exactly the
name ``gainsynth.cli`` with the ``cli/`` next to the ``gainsynth/`` that was imported.
Its submodules then load through that package's ``__path__``; no other top-level folder
(``tests``, ``benchmarks``, ``build``) becomes part of ``gainsynth``.
"""
from __future__ import annotations

import importlib.abc
import importlib.util
import sys
from pathlib import Path

NAME = "gainsynth.cli"


class _CliFinder(importlib.abc.MetaPathFinder):
    """Finds only ``gainsynth.cli``, in one checkout's ``cli/`` folder."""

    def __init__(self, cli_dir: Path) -> None:
        self.cli_dir = cli_dir

    def find_spec(self, fullname, path=None, target=None):
        if fullname != NAME:
            return None
        return importlib.util.spec_from_file_location(NAME, self.cli_dir / "__init__.py",
                                                      submodule_search_locations=[str(self.cli_dir)])


def install(package_dir: Path) -> bool:
    """Install the finder when ``package_dir`` is a checkout's ``gainsynth/``; True if installed."""
    here = package_dir.resolve()
    cli_dir = here.parent / "cli"
    if (here / "cli").is_dir() or not (cli_dir / "app.py").is_file():
        return False                               # installed package, or no checkout around it
    if not any(isinstance(f, _CliFinder) for f in sys.meta_path):
        sys.meta_path.insert(0, _CliFinder(cli_dir))
    return True
