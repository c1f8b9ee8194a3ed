"""Property-based fuzzing of the loader and the compiler (hypothesis).

Each example takes the text of a shipped diagram (``diagrams/**/*.yaml``, copied once per
module into a temporary folder so that subsystem files load relative to their real
neighbours), applies one or more random mutations to it, writes the mutant over the copy and
loads a diagram that uses it (the file itself, or a top-level diagram that includes it).
Then ``compile(d, t_end=0.01)`` and, if that succeeds, ``FusedSimulation(plan).run()``.

The property: every mutant ends

* normally, or
* in a `DiagramError` that names an existing file and, unless the problem is with the
  whole file (not UTF-8, unreadable), a line >= 1 and a column >= 1 inside that file, or
* in a `SimulationFault`;

never in another exception (a TypeError or KeyError from inside the engine is a bug) and
never in a hang (each example has a hypothesis deadline and a hard time limit).

Budget: ``BLOCKRUN_FUZZ_EXAMPLES`` (unset: 75 examples per test, derandomized, so CI is
reproducible and runs the same 300 mutants every time; the fuzzer's finds are kept as regular
cases in tests/diagrams/fuzz_found/; set: that many random examples per test, a new draw every run).
``BLOCKRUN_FUZZ_SEED`` fixes the seed of a random run. See docs/errors.md.
"""
from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import sys
from contextlib import contextmanager
from dataclasses import dataclass
from datetime import timedelta
from pathlib import Path
from typing import Callable, Iterator

import pytest
import yaml
from hypothesis import HealthCheck, find, given, note, seed, settings
from hypothesis import strategies as st

from blockrun.engine import DiagramError, FusedSimulation, SimulationFault, compile, load
from blockrun.engine.model.registry import all_types

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = ROOT / "diagrams"

T_END = 0.01            # s: a few steps of the base step
MAX_STEPS = 50          # a mutated tiny dt still runs only this many steps
DEADLINE_S = 5.0        # hypothesis deadline per example
HARD_LIMIT_S = 20.0     # SIGALRM: a real hang fails instead of blocking the run
MEMORY_HEADROOM = 3 << 30  # bytes an example may allocate: a runaway one fails with MemoryError

_examples = os.environ.get("BLOCKRUN_FUZZ_EXAMPLES", "").strip()
_seed = os.environ.get("BLOCKRUN_FUZZ_SEED", "").strip()
if _examples:  # a local session: random, as many examples as asked
    FUZZ = settings(max_examples=int(_examples), database=None, derandomize=False,
                    deadline=timedelta(seconds=DEADLINE_S), print_blob=True,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
else:          # CI: the same 75 examples every time
    FUZZ = settings(max_examples=75, database=None, derandomize=True,
                    deadline=timedelta(seconds=DEADLINE_S), print_blob=True,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


def _fuzz(test: Callable) -> Callable:
    test = FUZZ(test)
    if _seed and _examples:
        test = seed(int(_seed))(test)
    return test


# -- the copied tree -------------------------------------------------------------------------------


@dataclass(repr=False)
class Tree:
    root: Path                         # the copy of diagrams/
    files: list[str]                   # every diagram file, relative to root
    entries: dict[str, list[str]]      # file -> the files to load that read it (itself first)
    originals: dict[str, bytes]

    def __repr__(self) -> str:  # hypothesis prints the arguments of a failing example
        return f"Tree({self.root}, {len(self.files)} files)"


def _includes(d, acc: set[Path]) -> None:
    for spec in d.blocks.values():
        if spec.sub is not None:
            if spec.sub.path is not None:
                acc.add(spec.sub.path.resolve())
            _includes(spec.sub, acc)


@pytest.fixture(scope="module")
def tree(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Tree]:
    base = tmp_path_factory.mktemp("fuzz")
    root = base / "diagrams"
    shutil.copytree(SHIPPED, root)
    files = sorted(str(p.relative_to(root)) for p in root.rglob("*.yaml"))
    assert files, "no shipped diagrams to start from"
    entries: dict[str, list[str]] = {f: [f] for f in files}
    for f in files:
        try:
            d = load(root / f)
        except DiagramError:  # pragma: no cover - shipped diagrams load (test_shipped.py)
            continue
        used: set[Path] = set()
        _includes(d, used)
        for p in used:
            rel = str(p.relative_to(root.resolve()))
            if rel in entries and f not in entries[rel]:
                entries[rel].append(f)
    originals = {f: (root / f).read_bytes() for f in files}
    yield Tree(root, files, entries, originals)


# -- mutations on the YAML text ---------------------------------------------------------------------


@dataclass
class Pair:
    key: yaml.Node
    value: yaml.Node
    mapping: yaml.MappingNode


@dataclass
class Nodes:
    pairs: list[Pair]
    values: list[yaml.Node]            # every mapping value and sequence item
    strings: list[yaml.ScalarNode]     # every string scalar, keys too
    refs: list[yaml.ScalarNode]        # signal references (inputs and record values)
    port_keys: list[yaml.ScalarNode]   # port names in an 'inputs' mapping
    types: list[yaml.ScalarNode]       # values of 'type:' keys


def _compose(text: str) -> yaml.Node | None:
    try:
        return yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.YAMLError:
        return None


def _collect(root: yaml.Node | None) -> Nodes:
    nodes = Nodes([], [], [], [], [], [])

    def is_str(n: yaml.Node) -> bool:
        return isinstance(n, yaml.ScalarNode) and n.tag == "tag:yaml.org,2002:str"

    def refs_in(n: yaml.Node) -> None:
        if isinstance(n, yaml.ScalarNode):
            nodes.refs.append(n)
        elif isinstance(n, yaml.SequenceNode):
            nodes.refs.extend(v for v in n.value if isinstance(v, yaml.ScalarNode))
        elif isinstance(n, yaml.MappingNode):
            for k, v in n.value:
                if isinstance(k, yaml.ScalarNode):
                    nodes.port_keys.append(k)
                if isinstance(v, yaml.ScalarNode):
                    nodes.refs.append(v)

    seen: set[int] = set()

    def walk(n: yaml.Node) -> None:
        if id(n) in seen:
            return
        seen.add(id(n))
        if is_str(n):
            nodes.strings.append(n)
        if isinstance(n, yaml.MappingNode):
            for k, v in n.value:
                nodes.pairs.append(Pair(k, v, n))
                nodes.values.append(v)
                if isinstance(k, yaml.ScalarNode):
                    if k.value in ("inputs", "record"):
                        refs_in(v)
                    elif k.value == "type" and is_str(v):
                        nodes.types.append(v)
                walk(k)
                walk(v)
        elif isinstance(n, yaml.SequenceNode):
            for v in n.value:
                nodes.values.append(v)
                walk(v)

    if root is not None:
        walk(root)
    return nodes


def _span(n: yaml.Node) -> tuple[int, int]:
    return n.start_mark.index, n.end_mark.index


def _splice(text: str, edits: list[tuple[int, int, str]]) -> str:
    """Replace text[a:b] by s for each (a, b, s); spans must not overlap."""
    for a, b, s in sorted(edits, key=lambda e: e[0], reverse=True):
        text = text[:a] + s + text[b:]
    return text


def _pick(draw: st.DrawFn, items: list, label: str):
    """One of `items`, drawn by index so that a failing example prints short."""
    return items[draw(st.integers(0, len(items) - 1), label=label)]


_IDENT = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


def _scalar_text(value: str) -> str:
    """A YAML flow scalar that reads back as `value` (plain when it is an identifier)."""
    return value if _IDENT.match(value) and value not in ("null", "true", "false", "True", "False") \
        else json.dumps(value)


NUMBERS = ["0", "1", "-1", "2", "0.5", "-0.5", "3", "7", "100", "1.0e-9", "1.0e9", "1.0e308", "-1.0e308",
           "12345678901234567890", ".inf", "-.inf", ".nan", "1e-3", "4", "0.001"]
STRINGS = ["", " ", "x", "out", "in1", "a.b", "a.b.c.d", "1/0", "deg(", "sqrt(-1)", "-1e400", "10**400",
           "pi", "m * g", "[1, 2]", "++", "+-", "__import__", "k1_z", "rk4", "Gain", "\u00e9\u00e8",
           "\U0001F600", "\\", "'", "a: b", "- x", "#", "\t"]
LISTS = ["[]", "[1]", "[1, 2]", "[1.0, 2.0, 3.0]", "[a, b]", "[[1, 2], [3, 4]]", "[null]", "[true]",
         "[[]]", "[{}]", "[0, 1, 2, 3, 4, 5, 6, 7, 8, 9]"]
MAPPINGS = ["{}", "{a: 1}", "{type: Gain}", "{in: x}", "{t_end: 1}", "{blockrun: 1, blocks: {}}"]
NULLS = ["null", "~", ""]
BOOLS = ["true", "false"]
KINDS = {"number": NUMBERS, "list": LISTS, "mapping": MAPPINGS, "null": NULLS, "bool": BOOLS}
PORTS = ["out", "out1", "out2", "out9", "in", "in1", "in2", "in3", "position", "velocity", "angles",
         "rates", "u", "y", "z_d", "left_x", "omega", "x", "_", "out_", "Out"]


def _kind_of(n: yaml.Node) -> str:
    if isinstance(n, yaml.MappingNode):
        return "mapping"
    if isinstance(n, yaml.SequenceNode):
        return "list"
    return {"tag:yaml.org,2002:int": "number", "tag:yaml.org,2002:float": "number",
            "tag:yaml.org,2002:null": "null", "tag:yaml.org,2002:bool": "bool"}.get(n.tag, "string")


@st.composite
def identifiers(draw: st.DrawFn) -> str:
    return draw(st.one_of(st.sampled_from(PORTS), st.from_regex(r"[A-Za-z_][A-Za-z0-9_]{0,8}", fullmatch=True),
                          st.text(min_size=0, max_size=6)))


TYPES = sorted(all_types())


def m_delete_key(draw: st.DrawFn, text: str, nodes: Nodes) -> tuple[str, str] | None:
    if not nodes.pairs:
        return None
    p = _pick(draw, nodes.pairs, "pair")
    a, b = p.key.start_mark.index, p.value.end_mark.index
    if p.mapping.flow_style:
        m = re.match(r"\s*,\s*", text[b:])
        if m:
            b += m.end()
    return _splice(text, [(a, b, "")]), f"delete key {p.key.value!r} (line {p.key.start_mark.line + 1})"


def m_replace_value(draw: st.DrawFn, text: str, nodes: Nodes) -> tuple[str, str] | None:
    if not nodes.values:
        return None
    n = _pick(draw, nodes.values, "value")
    kinds = [k for k in [*KINDS, "string"] if k != _kind_of(n)]
    kind = draw(st.sampled_from(kinds))
    if kind == "string":
        new = json.dumps(draw(st.one_of(st.sampled_from(STRINGS), st.text(max_size=8))))
    else:
        new = draw(st.sampled_from(KINDS[kind]))
    a, b = _span(n)
    return _splice(text, [(a, b, new)]), f"replace {text[a:b][:40]!r} (line {n.start_mark.line + 1}) by {kind} {new!r}"


EXPRESSIONS = ["0", "-1", "1.0e-12", "1.0e12", ".inf", ".nan", "-0.0", "1/0", "0/0", "sqrt(-1)", "log(0)",
               "exp(1000)", "2**1024", "deg(90)", "rpm(-1)", "pi", "-pi", "1e-320", "[0, 0, 0]", "[1, .nan]"]


def m_change_number(draw: st.DrawFn, text: str, nodes: Nodes) -> tuple[str, str] | None:
    """A number (or an expression) replaced by another, often an edge value: the type stays
    plausible, so the mutant gets past the loader into the compiler and the run."""
    targets = [n for n in nodes.values if isinstance(n, yaml.ScalarNode) and _kind_of(n) in ("number", "string")]
    if not targets:
        return None
    n = _pick(draw, targets, "number")
    new = draw(st.sampled_from(EXPRESSIONS + NUMBERS))
    if not new.startswith("[") and draw(st.booleans()):
        new = json.dumps(new)  # the same value as an expression string
    a, b = _span(n)
    return _splice(text, [(a, b, new)]), f"number {text[a:b][:30]!r} -> {new} (line {n.start_mark.line + 1})"


def m_rename_port(draw: st.DrawFn, text: str, nodes: Nodes) -> tuple[str, str] | None:
    targets = nodes.refs + nodes.port_keys
    if not targets:
        return None
    n = _pick(draw, targets, "reference")
    old = str(n.value)
    name = draw(identifiers())
    if n in nodes.port_keys:
        new = name
    elif "." in old and draw(st.booleans()):
        new = old.rsplit(".", 1)[0] + "." + name
    else:
        new = old + "." + name
    a, b = _span(n)
    return _splice(text, [(a, b, _scalar_text(new))]), f"rename {old!r} -> {new!r} (line {n.start_mark.line + 1})"


def m_swap_refs(draw: st.DrawFn, text: str, nodes: Nodes) -> tuple[str, str] | None:
    if len(nodes.refs) < 2:
        return None
    i = draw(st.integers(0, len(nodes.refs) - 1))
    j = draw(st.integers(0, len(nodes.refs) - 1).filter(lambda v: v != i))
    x, y = nodes.refs[i], nodes.refs[j]
    (xa, xb), (ya, yb) = _span(x), _span(y)
    if xa == ya:
        return None
    return (_splice(text, [(xa, xb, text[ya:yb]), (ya, yb, text[xa:xb])]),
            f"swap {x.value!r} (line {x.start_mark.line + 1}) and {y.value!r} (line {y.start_mark.line + 1})")


def m_change_type(draw: st.DrawFn, text: str, nodes: Nodes) -> tuple[str, str] | None:
    if not nodes.types:
        return None
    n = _pick(draw, nodes.types, "type")
    new = draw(st.sampled_from([t for t in TYPES if t != n.value] or TYPES))
    a, b = _span(n)
    return _splice(text, [(a, b, new)]), f"type {n.value} -> {new} (line {n.start_mark.line + 1})"


def m_insert_unicode(draw: st.DrawFn, text: str, nodes: Nodes) -> tuple[str, str] | None:
    if nodes.strings:
        n = _pick(draw, nodes.strings, "string")
        a, b = _span(n)
    else:
        a, b = 0, len(text)
    at = draw(st.integers(a, max(a, b)))
    ins = draw(st.text(min_size=1, max_size=5))
    return text[:at] + ins + text[at:], f"insert {ins!r} at char {at}"


def m_duplicate_line(draw: st.DrawFn, text: str, nodes: Nodes) -> tuple[str, str] | None:
    lines = text.splitlines(keepends=True)
    if not lines:
        return None
    i = draw(st.integers(0, len(lines) - 1))
    line = lines[i] if lines[i].endswith("\n") else lines[i] + "\n"
    return "".join(lines[:i + 1] + [line] + lines[i + 1:]), f"duplicate line {i + 1}"


def m_indent(draw: st.DrawFn, text: str, nodes: Nodes) -> tuple[str, str] | None:
    lines = text.splitlines(keepends=True)
    if not lines:
        return None
    i = draw(st.integers(0, len(lines) - 1))
    how = draw(st.sampled_from(["+1", "+2", "+4", "-1", "-2", "-all", "tab"]))
    line = lines[i]
    body = line.lstrip(" ")
    indent = len(line) - len(body)
    if how == "tab":
        new = "\t" + line
    elif how == "-all":
        new = body
    else:
        new = " " * max(0, indent + int(how)) + body
    lines[i] = new
    return "".join(lines), f"indent line {i + 1} {how}"


STRUCTURE = [m_delete_key, m_replace_value, m_change_type, m_change_number]
REFERENCES = [m_rename_port, m_swap_refs]
TEXT = [m_insert_unicode, m_duplicate_line, m_indent]
ALL = STRUCTURE + REFERENCES + TEXT


def _mutate(draw: st.DrawFn, text: str, ops: list, count: int) -> tuple[str, list[str]]:
    done: list[str] = []
    for _ in range(count):
        op = _pick(draw, ops, "operator")
        out = op(draw, text, _collect(_compose(text)))
        if out is None:  # nothing to apply it to (the text no longer parses): change the text
            op = m_duplicate_line
            out = op(draw, text, _collect(None))
        if out is None:
            continue
        text, what = out
        done.append(f"{op.__name__[2:]}: {what}")
    return text, done


# -- the property ----------------------------------------------------------------------------------


class Hang(Exception):
    """An example ran past HARD_LIMIT_S."""


@contextmanager
def time_limit(seconds: float) -> Iterator[None]:
    if not hasattr(signal, "setitimer"):  # pragma: no cover - not POSIX
        yield
        return

    def on_alarm(signum, frame):
        raise Hang(f"the example ran for more than {seconds:g} s")
    old = signal.signal(signal.SIGALRM, on_alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


@contextmanager
def memory_limit(headroom: int) -> Iterator[None]:
    """Cap this process's address space at its current size + `headroom` while an example runs,
    so that a mutant that makes the engine allocate without bound fails fast instead of
    exhausting the machine."""
    try:
        import resource
        soft, hard = resource.getrlimit(resource.RLIMIT_AS)
        with open("/proc/self/statm") as f:
            size = int(f.read().split()[0]) * os.sysconf("SC_PAGE_SIZE")
    except (ImportError, OSError, ValueError):  # pragma: no cover - not Linux
        yield
        return
    cap = size + headroom
    if hard != resource.RLIM_INFINITY:
        cap = min(cap, hard)
    resource.setrlimit(resource.RLIMIT_AS, (cap, hard))
    try:
        yield
    finally:
        resource.setrlimit(resource.RLIMIT_AS, (soft, hard))


WHOLE_FILE = ("file is not valid UTF-8", "file not found", "not a file", "file is larger",
              "cannot read file", "the document nests deeper than", "invalid YAML",
              "the path contains a NUL byte", "cannot follow the path")


def _yaml_lines(raw: bytes) -> int:
    """Lines as YAML counts them: \r\n, \r, \n, and also NEL, LS and PS break a line."""
    text = raw.decode("utf-8", "replace").replace("\r\n", "\n")
    return 1 + sum(text.count(c) for c in "\n\r\x85\u2028\u2029")


def check_error(exc: DiagramError) -> None:
    """A DiagramError must say where: an existing file and (but for whole-file problems) a line."""
    text = exc.format()
    assert isinstance(exc.message, str) and exc.message.strip(), f"empty message: {text!r}"
    assert "Traceback" not in text, text
    loc = exc.loc
    assert loc.file not in ("", "<diagram>", "<command line>", "<api>"), f"no file in: {text}"
    assert Path(loc.file).is_file(), f"the error names a file that does not exist: {text}"
    if loc.line == 0:
        assert exc.message.startswith(WHOLE_FILE), f"an error without a line: {text}"
        return
    assert loc.line >= 1 and loc.col >= 1, text
    n_lines = _yaml_lines(Path(loc.file).read_bytes())
    assert loc.line <= n_lines, f"line {loc.line} is past the end of {loc.file} ({n_lines} lines): {text}"


def check_mutant(entry: Path) -> str:
    """Load, compile and run `entry`; returns how it ended ('ok', 'error', 'fault')."""
    with time_limit(HARD_LIMIT_S), memory_limit(MEMORY_HEADROOM):
        try:
            plan = compile(load(entry), t_end=T_END)
            sim = FusedSimulation(plan)
            sim.run(t_end=None if plan.n_steps <= MAX_STEPS else MAX_STEPS * plan.dt)
        except DiagramError as exc:
            check_error(exc)
            return "error"
        except SimulationFault as exc:
            assert exc.format().startswith("runtime error: "), exc.format()
            return "fault"
    return "ok"


def _run_example(tree: Tree, data: st.DataObject, ops: list, max_mutations: int) -> str:
    rel = data.draw(st.sampled_from(tree.files), label="file")
    entry = data.draw(st.sampled_from(tree.entries[rel]), label="entry")
    original = tree.originals[rel]
    count = data.draw(st.integers(1, max_mutations), label="mutations")
    target = tree.root / rel
    if data.draw(st.integers(0, 19), label="truncate?") == 0:  # 1 in 20: cut the file at a byte
        cut = data.draw(st.integers(0, len(original)), label="byte")
        mutant: bytes = original[:cut]
        done = [f"truncate at byte {cut}"]
    else:
        text, done = _mutate(data.draw, original.decode("utf-8"), ops, count)
        mutant = text.encode("utf-8", "surrogatepass")
    note(f"mutated {rel} ({'; '.join(done)}), loaded {entry}")
    note("mutant:\n" + mutant.decode("utf-8", "replace"))
    try:
        target.write_bytes(mutant)
        return check_mutant(tree.root / entry)
    finally:
        target.write_bytes(original)


# -- tests -----------------------------------------------------------------------------------------


def test_unmutated_diagrams_hold_the_property(tree: Tree) -> None:
    """The starting points: every shipped file, loaded on its own and through its includers."""
    ends = {}
    for rel in tree.files:
        for entry in tree.entries[rel]:
            ends[entry] = check_mutant(tree.root / entry)
    assert ends["quad_fl.yaml"] == "ok"
    assert ends["mass_spring.yaml"] == "ok"


def test_mutations_change_the_text(tree: Tree) -> None:
    """Each mutation operator does what it says on a small known text."""
    text = "blockrun: 1\nblocks:\n  c: {type: Constant, value: 1.0}\n  g: {type: Gain, inputs: [c]}\n" \
           "record:\n  y: g.out\n"
    nodes = _collect(_compose(text))
    assert [n.value for n in nodes.refs] == ["c", "g.out"]
    assert [n.value for n in nodes.types] == ["Constant", "Gain"]

    for op in ALL:
        out = op(_FirstDraw(), text, nodes)
        assert out is not None, op.__name__
        assert out[0] != text, op.__name__
    deleted, _ = m_delete_key(_FirstDraw(), text, nodes)
    assert "blockrun" not in deleted


class _FirstDraw:
    """A draw function that picks the first (or minimal) value of each strategy, for unit tests."""

    def __call__(self, strategy, label=None):
        return find(strategy, lambda _: True, settings=settings(database=None, max_examples=1))


@_fuzz
@given(data=st.data())
def test_fuzz_structure(tree: Tree, data: st.DataObject) -> None:
    """Delete keys, replace values by values of another type, change block types."""
    _run_example(tree, data, STRUCTURE, 2)


@_fuzz
@given(data=st.data())
def test_fuzz_references(tree: Tree, data: st.DataObject) -> None:
    """Rename ports in references and port names, swap references."""
    _run_example(tree, data, REFERENCES, 2)


@_fuzz
@given(data=st.data())
def test_fuzz_text(tree: Tree, data: st.DataObject) -> None:
    """Insert unicode into strings, duplicate lines, change indentation, truncate."""
    _run_example(tree, data, TEXT, 2)


@_fuzz
@given(data=st.data())
def test_fuzz_stacked(tree: Tree, data: st.DataObject) -> None:
    """Up to five mutations of any kind on the same file."""
    _run_example(tree, data, ALL, 5)


# -- what the fuzzer found, as regular cases ---------------------------------------------------------
# tests/diagrams/fuzz_found/*.yaml: each a minimal diagram reduced from a fuzzer crash, with the
# header of the bad-diagram catalogue ('# expect:' substrings of the error line, '# line: N|M').

FOUND = sorted((ROOT / "tests" / "diagrams" / "fuzz_found").glob("*.yaml"))


def _header(path: Path) -> tuple[list[str], set[int] | None]:
    expects: list[str] = []
    lines: set[int] | None = None
    for raw in path.read_bytes().decode("utf-8", "replace").splitlines():
        if not raw.startswith("#"):
            break
        key, sep, value = raw[1:].strip().partition(":")
        if sep and key.strip() == "expect":
            expects.append(value.strip())
        elif sep and key.strip() == "line":
            lines = {int(v) for v in value.split("|")}
    return expects, lines


CHILD_TIMEOUT_S = 20
CHILD_MEMORY_BYTES = 4 << 30


def _limit_child_memory() -> None:  # pragma: no cover - runs in the child
    import resource
    resource.setrlimit(resource.RLIMIT_AS, (CHILD_MEMORY_BYTES, CHILD_MEMORY_BYTES))


@pytest.mark.parametrize("path", FOUND, ids=[p.stem for p in FOUND])
def test_fuzz_found_case(path: Path) -> None:
    """A fuzzer finding must now be refused like any bad diagram: exit 2, one located error line.
    It runs in a child process with a time and memory limit: some findings were hangs."""
    expects, lines = _header(path)
    assert expects, f"{path.name}: no '# expect:' line"
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", PYTHONIOENCODING="utf-8")
    try:
        r = subprocess.run([sys.executable, "-m", "blockrun.engine.app.cli", "validate", path.name], cwd=path.parent,
                           env=env, capture_output=True, text=True, timeout=CHILD_TIMEOUT_S,
                           preexec_fn=_limit_child_memory if os.name == "posix" else None)
    except subprocess.TimeoutExpired:
        pytest.fail(f"'blockrun validate {path.name}' did not finish within {CHILD_TIMEOUT_S} s")
    err = r.stderr
    assert "Traceback" not in r.stdout + err, err[-3000:]
    assert r.returncode == 2, f"exit code {r.returncode}, stderr:\n{err[-3000:]}"
    first = err.split("\n")[0]
    m = re.match(rf"^{re.escape(path.name)}:(\d+):(\d+): error: ", first)
    assert m, f"expected '{path.name}:LINE:COL: error: ...', got:\n{err}"
    if lines is not None:
        assert int(m.group(1)) in lines, f"error at line {m.group(1)}, expected {sorted(lines)}:\n{first}"
    for sub in expects:
        assert sub in first, f"expected {sub!r} in the error line:\n{first}"
