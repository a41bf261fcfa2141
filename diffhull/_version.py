"""The package version (a module of its own, so that modules can read it without importing
the package that re-exports them)."""

__version__ = "0.1.0"
