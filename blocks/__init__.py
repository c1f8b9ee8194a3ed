"""blockrun's block library. Importing it registers every block family."""
from . import arithmetic, continuous, discrete, expression, logic, routing, sources, trigonometric, sensors, joystick, quadcopter, rigidbody, filters, trajectory, vector, navsensors, fmu  # noqa: F401
