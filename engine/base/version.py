"""blockrun's version, the one place it is written: pyproject.toml reads it from here (setuptools'
dynamic version), and run.json, ``blockrun --version`` and the compile cache's key read it
without importlib.metadata."""

__version__ = "0.1.0"
