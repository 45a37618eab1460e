"""Concrete systems declared as data through :mod:`ccdmpc.graph` (one package each)."""
