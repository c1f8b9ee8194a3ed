"""blockrun's block library. Importing it registers every block family."""
from . import arithmetic, continuous, discrete, logic, routing, sources, trigonometric  # noqa: F401
