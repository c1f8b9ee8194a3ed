"""The dtypes a port or signal may have, and the numpy type each is stored as.

A module of its own so that what only reads a plan (a cached run, its state layout) needs no
block machinery: engine/model/block.py, and pydantic with it, loads when a block is made.
"""
from __future__ import annotations

import numpy as np

#: A port's dtype: "any" is resolved from what is connected, at compile time.
DTYPES = ("float", "bool", "int", "any")
NUMPY_DTYPES = {"float": np.float64, "bool": np.bool_, "int": np.int64}
