"""Backends layer: the interpreter, fused and numba backends behind one protocol, and the one run driver (chunks, checks, faults, recording)."""
