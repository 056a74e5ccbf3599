"""The package's version (the same as pyproject.toml's), in a module of its own so that the modules
that record it (results.json, viewer.html) need not import the package's __init__, which imports them."""

__version__ = "0.1.0"
