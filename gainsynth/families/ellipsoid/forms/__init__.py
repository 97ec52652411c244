"""The ellipsoid family's forms, one module each (``whole_space``: 3-state, energy, 2-state; ``gsta``;
``gsta_curve`` with its polynomial proofs in ``curve_poly``; ``region``), and ``registry``: the one
name -> form map.  Import what you need from its module; this package exports nothing itself."""
