"""The version of pidsynth (kept in one place: the package, reports and result files read it here)."""

__version__ = "0.1.0"
