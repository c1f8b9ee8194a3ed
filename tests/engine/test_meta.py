"""Rules every block and module must keep: docstrings, strict params, tests, namespacing."""
from __future__ import annotations

import re
import sys
from pathlib import Path

import pydantic
import pytest

from blockrun.engine import Block, ParamsModel, Port
from blockrun.engine.model import registry

ROOT = Path(__file__).resolve().parents[2]
TYPES = registry.all_types()
LIBRARY = {n: c for n, c in TYPES.items() if not c.structural}


def test_library_is_large_enough():
    assert len(LIBRARY) >= 39  # the basic library of the core issue


@pytest.mark.parametrize("name", sorted(TYPES))
def test_block_docstring_states_formula_ports_and_units(name):
    doc = TYPES[name].__doc__ or ""
    assert len(doc.strip()) > 40, "docstring too short"
    if not TYPES[name].structural:
        assert re.search(r"[Pp]orts?\b", doc), "docstring must list the ports"
        assert re.search(r"=|→|->", doc), "docstring must give the formula"
        assert re.search(r"[Uu]nit|\[[a-zA-Z/^0-9 ]+\]|radian|seconds|\bs\b|rad", doc), "docstring must say units"


@pytest.mark.parametrize("name", sorted(TYPES))
def test_block_params_forbid_unknown_fields(name):
    cls = TYPES[name]
    assert issubclass(cls.Params, ParamsModel)
    assert cls.Params.model_config.get("extra") == "forbid"
    with pytest.raises(pydantic.ValidationError, match="Extra inputs are not permitted"):
        cls.Params.model_validate({"definitely_not_a_param": 1})


# Every registered block runs on every backend in tests/engine/test_conformance.py, which
# iterates the registry: a new block cannot skip it.


def test_block_class_checks_at_definition():
    with pytest.raises(TypeError, match="docstring"):
        class NoDoc(Block):
            outputs = (Port("out"),)

    with pytest.raises(TypeError, match="update"):
        class DiscreteWithoutUpdate(Block):
            """A block that declares a discrete state but no update (y = x, units: any)."""

            def dstate_shape(self):
                return ()

    with pytest.raises(TypeError, match="state_shape"):
        class DerivativeWithoutState(Block):
            """dx/dt = u, but no state declared (units: any)."""

            def derivative(self, t, u, x, xd, p):
                return u[0]

    with pytest.raises(TypeError, match="emit_output by hand.*not_traced"):
        class HandWrittenWithoutReason(Block):
            """y = u (units: any)."""

            def output(self, t, u, x, xd, p):
                return u[0]

            def emit_output(self, e, p):
                e.out(0, e.u(0))

    with pytest.raises(TypeError, match="ulps_reason"):
        class UlpsWithoutReason(Block):
            """y = u (units: any)."""

            max_ulps = 2

    with pytest.raises(TypeError, match="signature"):
        class WrongSignature(Block):
            """y = u (units: any)."""

            def output(self, t, u, p):
                return u[0]


def test_engine_and_blocks_never_import_under_bare_names():
    import blockrun.blocks  # noqa: F401
    import blockrun.engine.app.cli  # noqa: F401
    assert "engine" not in sys.modules and "blocks" not in sys.modules


def test_no_source_file_imports_the_bare_package_names():
    bare = re.compile(r"^\s*(from|import)\s+(engine|blocks)\b", re.M)
    offenders = [str(p.relative_to(ROOT)) for folder in ("engine", "blocks", "tests", "benchmarks")
                 for p in (ROOT / folder).rglob("*.py") if bare.search(p.read_text())]
    assert offenders == []


def test_engine_does_not_import_the_library():
    offenders = [p.name for p in (ROOT / "engine").rglob("*.py")
                 if re.search(r"^\s*(from|import)\s+blockrun\.blocks", p.read_text(), re.M)]
    assert offenders == []
