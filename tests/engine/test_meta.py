"""Rules every block and module must keep: docstrings, strict params, tests, namespacing."""
from __future__ import annotations

import pkgutil
import re
import sys
import tokenize
from pathlib import Path

import pydantic
import pytest

from blockrun.engine import Block, ParamsModel, Port
from blockrun.engine.app.docs import _example_ports
from blockrun.engine.model import registry
from blockrun.engine.model.params import numeric_fields

ROOT = Path(__file__).resolve().parents[2]
TYPES = registry.all_types()
LIBRARY = {n: c for n, c in TYPES.items() if not c.structural}


def _public_block_classes(module) -> list[type]:
    return [v for k, v in vars(module).items() if isinstance(v, type) and issubclass(v, Block)
            and v.__module__ == module.__name__ and not k.startswith("_")]


def test_every_library_module_is_imported_and_every_block_class_registered():
    """A family module the package forgets to import, or a block class without @register,
    would be a block no diagram can use (and no other test would notice)."""
    import blockrun.blocks
    modules = sorted(m.name for m in pkgutil.iter_modules(blockrun.blocks.__path__))
    assert modules, "no block modules found"
    for name in modules:
        module = sys.modules.get(f"blockrun.blocks.{name}")
        assert module is not None, f"blockrun/blocks/__init__.py does not import the family module '{name}'"
        for cls in _public_block_classes(module):
            assert TYPES.get(cls.type_name) is cls, f"{module.__name__}.{cls.__name__} is not registered: add @register"


# A port named <stem><number> (in1, out2) is documented by its stem with any index (in1 ... in_n,
# out_k): the number of ports follows a param. Expression's ports are the names in its formula.
_NUMBERED = re.compile(r"^([a-z]+)\d+$")
PORTS_NAMED_BY_PARAMS = {"Expression"}


def _names_port(doc: str, port: str) -> bool:
    numbered = _NUMBERED.match(port)
    stem = re.escape(numbered.group(1)) + r"(\d+|_?[a-z]|<[a-z]+>)" if numbered else re.escape(port)
    return re.search(rf"(?<![\w.]){stem}(?![\w(])", doc) is not None


@pytest.mark.parametrize("name", sorted(n for n in TYPES if n not in PORTS_NAMED_BY_PARAMS))
def test_block_docstring_names_every_port(name):
    """Every input and output of the block's example instance appears in its docstring, which
    is the reference text of `blockrun blocks TYPE` and docs/blocks."""
    cls = TYPES[name]
    doc = cls.__doc__ or ""
    assert len(doc.strip()) > 40, "docstring too short"
    ins, outs = _example_ports(cls)
    missing = [p.name for p in ins + outs if not _names_port(doc, p.name)]
    assert not missing, f"{name}'s docstring does not name its ports {missing}"


def test_port_naming_rule_can_fail():
    assert _names_port("``in1`` ... ``in_n`` -> ``out``", "in7")
    assert _names_port("out_k = in[a_k : b_k]", "out2")
    assert not _names_port("out = in1 + in2", "in")        # 'in' only inside in1, in2
    assert not _names_port("the gain of the block", "in")
    assert not _names_port("y = Integrator.out(t)", "out")  # another block's port


# Units of params: '[...]' at the end of the description. Atoms are SI (and derived) symbols,
# '-' for dimensionless, or a placeholder for a unit that depends on what is connected.
UNIT_SYMBOLS = {"m", "s", "kg", "rad", "N", "Hz", "uT", "V", "A", "W", "Pa", "K", "1", "-"}
UNIT_WORDS = re.compile(r"(any unit(, e\.g\. \w+)?|(input|output|state|signal|measurement) unit|unit(?! of)"
                        r"|unit of (?P<port>\w+)|normalized volts)")
_UNIT_TAIL = re.compile(r"\[([^\[\]]+)\]\s*$")


def unit_problem(unit: str, ports: set[str]) -> str | None:
    """Why `unit` (the text between the brackets) does not parse, or None: products (a space),
    quotients (/), powers (^2, ^-1), sqrt(...), parentheses, and a list ('s, -') of units."""
    rest = unit
    for match in UNIT_WORDS.finditer(unit):
        port = match.group("port")
        if port is not None and port not in ports:
            return f"'unit of {port}' names no port of the block (ports: {sorted(ports)})"
        rest = rest.replace(match.group(0), "1", 1)
    for token in re.split(r"[\s/*(),]+|\^-?(?:\d+|k)|sqrt", rest):
        if token and token not in UNIT_SYMBOLS:
            return f"unknown unit '{token}' (known: {sorted(UNIT_SYMBOLS)}, or a placeholder like 'output unit')"
    return None


def test_unit_rule_can_fail():
    assert unit_problem("kg m^2", set()) is None
    assert unit_problem("rad/s^2/sqrt(Hz)", set()) is None
    assert unit_problem("output unit / (input unit s)", set()) is None
    assert unit_problem("unit of in", {"in"}) is None
    assert "unknown unit 'kgm'" in unit_problem("kgm", set())
    assert "names no port" in unit_problem("unit of x", {"in"})
    assert "unknown unit 'sec'" in unit_problem("m/sec", set())


@pytest.mark.parametrize("name", sorted(TYPES))
def test_every_param_is_described_and_numeric_params_give_a_unit(name):
    """`blockrun blocks TYPE` and the editor show the description; a number without a unit is
    a trap (deg or rad? Hz or rad/s?)."""
    cls = TYPES[name]
    ins, outs = _example_ports(cls)
    ports = {p.name for p in ins + outs}
    numeric = set(numeric_fields(cls.Params))
    for param, f in cls.Params.model_fields.items():
        if f.exclude:  # computed by the model itself, never written in a diagram
            continue
        assert (f.description or "").strip(), f"{name}.{param} has no description"
        if param in numeric:
            tail = _UNIT_TAIL.search(f.description)
            assert tail, f"{name}.{param}: end its description with its unit in brackets, e.g. [m/s] or [-]"
            problem = unit_problem(tail.group(1), ports)
            assert problem is None, f"{name}.{param} [{tail.group(1)}]: {problem}"


def _tested_names(path: Path) -> set[str]:
    """Names a test file uses in code: identifiers, string literals that are a name, and block
    types in YAML text (`type: Name`), but not comments or prose in docstrings."""
    found: set[str] = set()
    with open(path, "rb") as f:
        for tok in tokenize.tokenize(f.readline):
            if tok.type == tokenize.NAME:
                found.add(tok.string)
            elif tok.type == tokenize.STRING:
                text = tok.string.strip("rbfuRBFU").strip("\"'")
                found.add(text)
                found.update(re.findall(r"type:\s*[\"']?(\w+)", text))
    return found


@pytest.mark.parametrize("name", sorted(LIBRARY))
def test_block_is_used_by_its_family_test_file(name):
    """Each library block has its unit tests (hand-computed values) in the test file of its
    module: blocks/discrete.py -> tests/blocks/test_discrete.py. Backend agreement is the
    conformance test's, which runs every registered block (tests/engine/test_conformance.py)."""
    module = TYPES[name].__module__.rsplit(".", 1)[1]
    path = ROOT / "tests" / "blocks" / f"test_{module}.py"
    assert path.is_file(), f"{name} is defined in blocks/{module}.py: its tests go in {path.relative_to(ROOT)}"
    assert name in _tested_names(path), f"{path.relative_to(ROOT)} does not use {name} (comments do not count)"


@pytest.mark.parametrize("name", sorted(TYPES))
def test_block_params_forbid_unknown_fields(name):
    cls = TYPES[name]
    assert issubclass(cls.Params, ParamsModel)
    assert cls.Params.model_config.get("extra") == "forbid"
    with pytest.raises(pydantic.ValidationError, match="Extra inputs are not permitted"):
        cls.Params.model_validate({"definitely_not_a_param": 1})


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
