"""The 100-block chain workload: 50 (Gain, Sum) pairs between an integrator's output and
its input, so that x' = -x overall (each pair computes 2 v - v; the last one -(2 v) + v)."""
from __future__ import annotations

PAIRS = 50


def chain_yaml(pairs: int = PAIRS, t_end: float = 10.0, dt: float = 1e-3) -> str:
    lines = ["blockrun: 1", "name: chain", f"simulation: {{t_end: {t_end}, dt: {dt}, solver: rk4}}", "blocks:",
             f"  x: {{type: Integrator, initial: 1.0, inputs: [s{pairs}]}}"]
    prev = "x"
    for i in range(1, pairs + 1):
        signs = "-+" if i == pairs else "+-"
        lines.append(f"  g{i}: {{type: Gain, gain: 2.0, inputs: [{prev}]}}")
        lines.append(f"  s{i}: {{type: Sum, signs: \"{signs}\", inputs: [g{i}, {prev}]}}")
        prev = f"s{i}"
    lines += ["record:", "  x: x"]
    return "\n".join(lines) + "\n"


def straight_line_source(pairs: int = PAIRS) -> str:
    """A hand-written-style straight-line Python RK4 step of the same model (the baseline)."""
    body = ["def f(v):"]
    for i in range(1, pairs + 1):
        body.append("    g = 2.0 * v")
        body.append("    v = -g + v" if i == pairs else "    v = g - v")
    body.append("    return v")
    step = """
def run(x, n, h):
    for _ in range(n):
        k1 = f(x)
        k2 = f(x + 0.5 * h * k1)
        k3 = f(x + 0.5 * h * k2)
        k4 = f(x + h * k3)
        x = x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return x
"""
    return "\n".join(body) + "\n" + step
