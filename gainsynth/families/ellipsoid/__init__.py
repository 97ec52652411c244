"""The ``ellipsoid`` family: an attractive invariant ellipsoid for ||xi|| <= L.

``family.py`` is the family (``EllipsoidFamily``, ``EllipsoidOptions``); ``plan.py`` the search policy;
``form.py`` the interface every form implements; ``forms/`` the six forms and their registry;
``recheck.py`` the re-derivation of a stored certificate (``gainsynth verify``); ``exact.py``,
``bounds.py``, ``energy_cascade.py``, ``certificate.py``, ``sdp.py``, ``level_search.py``,
``symbolic.py`` and ``hooks.py`` what they say.  docs/architecture.md ("Forms") has the map.
"""
from gainsynth.families.ellipsoid.certificate import EllipsoidCertificate
from gainsynth.families.ellipsoid.exact import S0, Normalisation
from gainsynth.families.ellipsoid.family import EllipsoidFamily, EllipsoidOptions
from gainsynth.families.ellipsoid.forms.registry import FORM_NAMES, FORMS
from gainsynth.families.ellipsoid.level_search import _CACHE

__all__ = ["EllipsoidFamily", "EllipsoidOptions", "EllipsoidCertificate", "FORM_NAMES", "FORMS", "Normalisation",
           "S0", "_CACHE"]
