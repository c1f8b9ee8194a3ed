"""Safe YAML loading that keeps line/column marks and rejects duplicate keys and tags.

Mappings become `LocDict` and sequences `LocList`; both remember where they and
each of their items start, so later errors can point at the exact key or value.
Only the core YAML types (str, int, float, bool, null, map, seq) are accepted:
any other tag (``!!python/object``, ``!!binary``, a custom ``!thing``) is an error.
"""
from __future__ import annotations

import gc
import re
from pathlib import Path
from typing import Any, Callable

import yaml

from ..base import limits
from ..base.errors import DiagramError, DiagramWarning, Location
from ..base.textfile import read_text

_CORE = "tag:yaml.org,2002:"
_ALLOWED_SCALAR_TAGS = {_CORE + t for t in ("str", "int", "float", "bool", "null")}


class LocDict(dict):
    """A dict that knows its own location and the location of each key and value."""

    loc: Location
    key_locs: dict
    value_locs: dict

    def loc_of(self, key: Any) -> Location:
        return self.value_locs.get(key, self.key_locs.get(key, self.loc))

    def key_loc(self, key: Any) -> Location:
        return self.key_locs.get(key, self.loc)


class LocList(list):
    """A list that knows its own location and the location of each item."""

    loc: Location
    item_locs: list

    def loc_of(self, index: int) -> Location:
        if 0 <= index < len(self.item_locs):
            return self.item_locs[index]
        return self.loc


class _Loader(yaml.SafeLoader):
    """SafeLoader with the YAML 1.2 core schema's resolvers (see `_RESOLVERS`)."""


# How a plain (unquoted) scalar is typed: the YAML 1.2 core schema
# (https://yaml.org/spec/1.2.2/#1032-tag-resolution), first match wins. PyYAML implements
# YAML 1.1, which reads some plain values differently (012 is octal 10, 1:30 is 90, yes/on are
# true, 1_000 is 1000): a form that YAML 1.1 and 1.2 readers take for different values is
# refused with a located message (tag _YAML11_NUMBER) rather than read one way here and
# another way by other tools. docs/format.md has the table, form by form.
_YAML11_NUMBER = "tag:blockrun,2025:yaml11-number"  # private: never written by a user
_DIGITS_AND_SIGNS = list("-+0123456789")
_PYYAML_RX = {tag: rx for resolvers in yaml.SafeLoader.yaml_implicit_resolvers.values() for tag, rx in resolvers}
_RESOLVERS: list[tuple[str, Any, list[str]]] = [  # tag, regex (text or compiled), first characters
    (_CORE + "null", r"^(?:~|null|Null|NULL|)$", ["~", "n", "N", ""]),
    (_CORE + "bool", r"^(?:true|True|TRUE|false|False|FALSE)$", list("tTfF")),
    (_CORE + "int", r"^(?:[-+]?(?:0|[1-9][0-9]*)|0x[0-9a-fA-F]+)$", _DIGITS_AND_SIGNS),
    # (YAML 1.2's float also matches plain digits, which the int rule above has taken: here a
    # dot or an exponent is required, so that 012 falls through to the refusal below)
    (_CORE + "float", r"""^(?:[-+]?(?:\.[0-9]+|[0-9]+\.[0-9]*)(?:[eE][-+]?[0-9]+)?|[-+]?[0-9]+[eE][-+]?[0-9]+
                          |[-+]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN))$""", _DIGITS_AND_SIGNS + ["."]),
    # numbers only YAML 1.1 reads (or reads differently): binary, octal, a signed or
    # '_'-separated hexadecimal, and digits that the rules above did not take (a leading zero,
    # '_' separators). Base-60 forms (1:30) are not here: YAML 1.2 reads them as text, and text
    # is not a number (the expression says so). Each run of digits is matched as (?=(X))\N, which
    # never backtracks into X: a megabyte of digits fails in milliseconds, not seconds.
    (_YAML11_NUMBER, r"""^[-+]?(?:0b(?=([0-1_]+))\1|0o(?=([0-7_]+))\2|0x(?=([0-9a-fA-F_]+))\3
                              |(?:[0-9](?=([0-9_]*))\4(?:\.(?=([0-9_]*))\5)?|\.[0-9](?=([0-9_]*))\6)
                               (?:[eE][-+]?[0-9]+)?)$""",
     _DIGITS_AND_SIGNS + ["."]),
    # YAML 1.1's dates would be text in YAML 1.2, and text in a number's place is an expression
    # (2001-12-14 is 1975): refused (see `_refuse_yaml11`), quoting makes it text.
    (_CORE + "timestamp", _PYYAML_RX[_CORE + "timestamp"], list("0123456789")),
    # '<<' would merge mappings in YAML 1.1: refused, never silently a plain key
    (_CORE + "merge", _PYYAML_RX[_CORE + "merge"], ["<"]),
]
_Loader.yaml_implicit_resolvers = {}
for _tag, _rx, _first in _RESOLVERS:
    _Loader.add_implicit_resolver(_tag, re.compile(_rx, re.X) if isinstance(_rx, str) else _rx, _first)

#: plain words YAML 1.1 readers (PyYAML's default, libyaml-based tools, many editors) take for
#: booleans and blockrun (YAML 1.2) reads as text: a warning where a file uses one. y/Y/n/N are
#: left out on purpose: the YAML 1.1 spec lists them, but PyYAML, libyaml and SnakeYAML read
#: them as text, and x/y/z are the natural names of coordinates (docs/format.md).
YAML11_BOOLS = frozenset(f(w) for w in ("yes", "no", "on", "off") for f in (str.lower, str.title, str.upper))


#: libyaml-backed twin of _Loader (None when PyYAML was built without libyaml)
_FastLoader: Any = None
if getattr(yaml, "__with_libyaml__", False):
    class _FastLoader(yaml.CSafeLoader):  # type: ignore[no-redef]
        """_Loader's YAML 1.2 resolvers on libyaml's parser."""
    _FastLoader.yaml_implicit_resolvers = _Loader.yaml_implicit_resolvers

_SEPARATOR = re.compile(r"[,\n]")
_STR, _INT, _FLOAT = _CORE + "str", _CORE + "int", _CORE + "float"
#: Plain integers longer than this are refused: 10**309 is already beyond a float.
MAX_INT_DIGITS = 310
_PLAIN_INT = re.compile(r"^[-+]?(?:0|[1-9][0-9]*)$")
_PLAIN_FLOAT = re.compile(r"^[-+]?(?:[0-9]+\.[0-9]*|\.[0-9]+|[0-9]+)(?:[eE][-+]?[0-9]+)?$")


def _loc(mark: Any, file: str) -> Location:
    return Location(file, mark.line + 1, mark.column + 1)


class _Builder:
    def __init__(self, file: str, loader: _Loader, warnings: list[DiagramWarning] | None = None) -> None:
        self.file = file
        self.loader = loader
        self.warnings = warnings
        self.memo: dict[int, Any] = {}
        self.building: set[int] = set()  # the collections being built, from the root down
        self.sizes: dict[int, int] = {}
        self.max_nesting = limits.get("nesting")

    def expanded_size(self, node: yaml.Node) -> int:
        """How many scalars `node` stands for with every alias expanded (memoized); refuses a
        tagged mapping or list on the way (one walk does both: large files load faster)."""
        key = id(node)
        if key not in self.sizes:
            self.sizes[key] = 0  # a recursive alias counts as nothing more
            if isinstance(node, yaml.MappingNode):
                _check_collection_tag(node, _CORE + "map", self.file)
                total = sum(self.expanded_size(k) + self.expanded_size(v) for k, v in node.value)
            elif isinstance(node, yaml.SequenceNode):
                _check_collection_tag(node, _CORE + "seq", self.file)
                total = sum(self.expanded_size(v) for v in node.value)
            else:
                total = 1
            self.sizes[key] = total
        return self.sizes[key]

    def build(self, node: yaml.Node, depth: int = 0) -> Any:
        if depth > self.max_nesting:
            raise DiagramError(f"the document nests deeper than {self.max_nesting} levels",
                               _loc(node.start_mark, self.file), hint=limits.how_to_raise("nesting"))
        key = id(node)
        if key in self.building:  # an alias inside the collection it names: a value that contains itself
            raise DiagramError("a YAML alias (*name) is used inside the collection it names (&name), "
                               "which would contain itself", _loc(node.start_mark, self.file),
                               hint="an alias may only repeat a value defined before and outside it")
        if key in self.memo:  # an alias: share the object, never expand it again
            return self.memo[key]
        if isinstance(node, (yaml.MappingNode, yaml.SequenceNode)):
            self.building.add(key)
            try:
                return self._collection(node, key, depth)
            finally:
                self.building.discard(key)
        return self._scalar_node(node, key)

    def _collection(self, node: yaml.Node, key: int, depth: int) -> Any:
        if isinstance(node, yaml.MappingNode):
            out = LocDict()
            out.loc, out.key_locs, out.value_locs = _loc(node.start_mark, self.file), {}, {}
            self.memo[key] = out
            for knode, vnode in node.value:
                k = self.build(knode, depth + 1)  # a merge key '<<' is refused here
                if isinstance(k, (dict, list)):
                    raise DiagramError("a mapping key must be a plain value",
                                       _loc(knode.start_mark, self.file))
                if k in out:
                    first = out.key_locs[k]
                    raise DiagramError(f"duplicate key '{k}' (first defined at line {first.line})",
                                       _loc(knode.start_mark, self.file),
                                       hint="each key may appear once in a mapping; remove or rename one")
                out.key_locs[k] = _loc(knode.start_mark, self.file)
                out.value_locs[k] = _loc(vnode.start_mark, self.file)
                out[k] = self.build(vnode, depth + 1)
            return out
        if isinstance(node, yaml.SequenceNode):
            out = LocList()
            out.loc, out.item_locs = _loc(node.start_mark, self.file), []
            self.memo[key] = out
            for item in node.value:
                out.item_locs.append(_loc(item.start_mark, self.file))
                out.append(self.build(item, depth + 1))
            return out

    def _scalar_node(self, node: yaml.Node, key: int) -> Any:
        if node.tag not in _ALLOWED_SCALAR_TAGS:
            _refuse_yaml11(node, self.file)
            raise DiagramError(f"YAML tag '{node.tag}' is not allowed",
                               _loc(node.start_mark, self.file),
                               hint="diagrams are plain data: use numbers, strings, lists and mappings "
                                    "(quote a value such as a date to make it a string)")
        value = self.scalar(node)
        self.memo[key] = value
        return value

    def scalar(self, node: yaml.ScalarNode) -> Any:
        """A scalar's value; plain decimal numbers and strings skip PyYAML's constructor machinery."""
        tag, text = node.tag, node.value
        if tag == _STR:
            if text in YAML11_BOOLS and not node.style and self.warnings is not None:
                self.warnings.append(_bool_word_warning(text, _loc(node.start_mark, self.file)))
            return text
        if tag == _INT and _PLAIN_INT.match(text):
            if len(text) > MAX_INT_DIGITS:  # Python refuses to convert over 4,300 digits, floats end at 1.8e308
                raise DiagramError(f"the number {_shown(text, 20)} has {len(text.lstrip('+-')):,} digits: "
                                   f"it is beyond any value a parameter can hold (about 1.8e308)",
                                   _loc(node.start_mark, self.file), hint="write it in scientific notation, e.g. 1e300")
            return int(text)
        if tag == _FLOAT and _PLAIN_FLOAT.match(text):
            return float(text)
        return self.loader.construct_object(node, deep=True)


def _bool_word_warning(word: str, loc: Location) -> DiagramWarning:
    meaning = "true" if word.lower() in ("yes", "on") else "false"
    return DiagramWarning(f"'{word}' is read as the text '{word}', but YAML 1.1 readers (PyYAML, many "
                          f"editors and tools) read it as the boolean {meaning}", loc,
                          hint=f"rename it, or quote it ('{word}') so that every YAML reader agrees")


def _shown(text: str, limit: int = 40) -> str:
    """`text` for a message: at most `limit` characters."""
    return text if len(text) <= limit else text[:limit] + "..."


def _yaml11_reading(text: str) -> str:
    """What a YAML 1.1 reader (PyYAML's SafeLoader) makes of the plain scalar `text`, for a message."""
    if len(text) > 100:  # PyYAML's pure-Python parser would take seconds on a megabyte of digits
        return "a number"
    try:
        value = yaml.load(text, Loader=yaml.SafeLoader)
    except (yaml.YAMLError, ValueError):  # e.g. more digits than Python converts
        return "a number"
    return _number_text(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else "text"


def _number_text(value: int | float) -> str:
    """repr(value), shortened; "a number" for an int too long for Python to print."""
    try:
        return _shown(repr(value))
    except ValueError:
        return "a number"


def _refuse_yaml11(node: yaml.ScalarNode, file: str) -> None:
    """Raise the located refusal of a plain scalar that YAML 1.1 and YAML 1.2 readers take for
    different values (a number form only one of them has, a date, '<<'); return for other tags."""
    text, loc = node.value, _loc(node.start_mark, file)
    if node.tag == _CORE + "merge":
        raise DiagramError("YAML merge keys ('<<') are not supported", loc,
                           hint="write the keys out, or use params for shared values")
    if node.tag == _CORE + "timestamp":
        raise DiagramError(f"{_shown(text)} looks like a date: YAML 1.1 reads it as a timestamp, YAML 1.2 "
                           "as text", loc, hint=f"quote it ('{_shown(text)}') if you mean text")
    if node.tag != _YAML11_NUMBER:
        return
    old, new = _yaml11_reading(text), "text"
    sign, digits = ("-" if text[0] == "-" else ""), text.lstrip("+-")
    shown = _shown(text)
    if digits[:2] in ("0b", "0o"):
        base, what = (2, "binary") if digits[1] == "b" else (8, "octal")
        try:
            value = _number_text(int(sign + digits[2:].replace("_", ""), base))
        except ValueError:  # not digits of that base
            value = "a number"
        if base == 8 and re.fullmatch(r"0o[0-7]+", text):
            new = value
        spelled = f" ({value})" if value != "a number" else ""
        raise DiagramError(f"{shown}: {what} numbers are not accepted ({_readings(old, new)})", loc,
                           hint=f"write it in decimal{spelled}, or quote it ('{shown}') if you mean text")
    if "_" in text:
        raise DiagramError(f"{shown}: '_' between digits is YAML 1.1 only ({_readings(old, new)})", loc,
                           hint=f"write {_shown(text.replace('_', ''))}, or quote it ('{shown}') if you mean text")
    if digits[:2] == "0x":
        raise DiagramError(f"{shown}: a sign before a hexadecimal number is YAML 1.1 only "
                           f"({_readings(old, new)})", loc,
                           hint="write it in decimal" + (f" ({old})" if old != "a number" else ""))
    decimal = _shown(sign + (digits.lstrip("0") or "0"))  # what YAML 1.2 reads: the digits in base 10
    raise DiagramError(f"{shown}: a number with a leading zero is not accepted ({_readings(old, decimal)})", loc,
                       hint=f"write {decimal} (YAML 1.1 reads a leading zero as octal), "
                            f"or quote it ('{shown}') if you mean text")


def _readings(old: str, new: str) -> str:
    """'YAML 1.1 reads it as OLD, YAML 1.2 as NEW', for a refusal."""
    if old == new:
        return f"YAML 1.1 and 1.2 read it as {old}"
    return f"YAML 1.1 reads it as {old}, YAML 1.2 as {new}"


def _check_collection_tag(node: yaml.Node, plain: str, file: str) -> None:
    if node.tag != plain:
        raise DiagramError(f"YAML tag '{node.tag}' is not allowed", _loc(node.start_mark, file),
                           hint="diagrams are plain data: remove the tag")


#: above this many characters, a file libyaml refuses is not parsed again in Python for its
#: message (docs/limits.md): 200,000 characters take about 0.7 s to re-parse
PYTHON_REPARSE_MAX = 200_000


def _compose(text: str) -> tuple[Any, Any]:
    """The loader and the document's node tree.

    libyaml (PyYAML's C parser) composes about four times faster than the pure-Python
    parser; a document it refuses is parsed again in Python, whose messages are the
    documented ones (docs/errors.md), so the fast path changes no error. Past
    `PYTHON_REPARSE_MAX` characters that second parse would take seconds (about 3.5 us per
    byte): libyaml's own message is given, located as precisely.
    """
    if _FastLoader is not None:
        fast = _FastLoader(text)
        try:
            return fast, fast.get_single_node()
        except yaml.YAMLError:
            fast.dispose()
            if len(text) > PYTHON_REPARSE_MAX:
                raise
    loader = _Loader(text)
    return loader, loader.get_single_node()


def _check_value_count(text: str, file: str) -> None:
    """Refuse, before parsing, a file with far more values than the 'yaml_values' limit.

    Every value but the first follows a comma or starts a line, so commas + lines bound
    the number of values a file writes out; parsing a huge one would take seconds.
    """
    limit = limits.get("yaml_values")
    if len(text) <= limit:
        return
    count, pos = 0, -1
    for m in _SEPARATOR.finditer(text):
        count += 1
        if count > limit:
            pos = m.start()
            break
    if pos < 0:
        return
    before = text[:pos]
    line = before.count("\n") + 1
    raise DiagramError(f"the file writes more than {limit:,} values (lines and list items)",
                       Location(file, line, pos - (before.rfind("\n") + 1) + 1),
                       hint=limits.how_to_raise("yaml_values"))


def parse_yaml(text: str, file: str = "<diagram>", require_mapping: bool = False,
               inspect: Callable[[Any, Callable[[Any], Location]], None] | None = None,
               warnings: list[DiagramWarning] | None = None) -> Any:
    """Parse YAML text into LocDict/LocList/scalars, or raise a located DiagramError.

    `inspect(node, locate)` sees the checked node tree before it is built into Python values
    (building is the slow part of loading a big file): it may refuse the document early,
    e.g. for too many blocks; `locate(node)` gives a node's Location. Warnings (a plain word
    that YAML 1.1 readers take for a boolean, see `YAML11_BOOLS`) are appended to `warnings`
    when it is given, in file order."""
    # Python's cyclic garbage collector is paused while the file is parsed: parsing allocates
    # several objects per node, none of them in a cycle, and in a process with a large heap
    # the collections this triggers are slow (measured with 3 million live objects: a
    # 40,000-value file refused in 0.32 s instead of 0.53 s)
    collecting = gc.isenabled()
    gc.disable()
    try:
        return _parse(text, file, require_mapping, inspect, warnings)
    finally:
        if collecting:
            gc.enable()


def _parse(text: str, file: str, require_mapping: bool,
           inspect: Callable[[Any, Callable[[Any], Location]], None] | None,
           warnings: list[DiagramWarning] | None) -> Any:
    max_bytes = limits.get("file_bytes")
    if len(text.encode("utf-8", "surrogatepass")) > max_bytes:
        raise DiagramError(f"file is larger than {max_bytes:,} bytes", Location(file),
                           hint=limits.how_to_raise("file_bytes"))
    _check_value_count(text, file)
    loader = None
    try:
        loader, node = _compose(text)
        if node is None:
            raise DiagramError("the file is empty", Location(file, 1, 1),
                               hint="a diagram starts with 'blockrun: 1'")
        found: list[DiagramWarning] = []  # kept only if the file loads
        builder = _Builder(file, loader, found if warnings is not None else None)
        max_values = limits.get("yaml_values")
        if builder.expanded_size(node) > max_values:
            raise DiagramError(f"the document's aliases (&a, *a) expand to more than {max_values:,} values",
                               _loc(node.start_mark, file), hint=limits.how_to_raise("yaml_values"))
        if require_mapping and not isinstance(node, yaml.MappingNode):
            raise DiagramError("a diagram must be a mapping (key: value lines), not "
                               + ("a list" if isinstance(node, yaml.SequenceNode) else "a single value"),
                               _loc(node.start_mark, file), hint="a diagram starts with 'blockrun: 1'")
        if inspect is not None:
            inspect(node, lambda n: _loc(n.start_mark, file))
        data = builder.build(node)
        if warnings is not None:
            warnings.extend(found)
        return data
    except yaml.MarkedYAMLError as exc:
        if "maximum nesting depth" in str(exc.problem):  # libyaml's own depth limit, on a big file
            raise _too_deep(text, file) from None
        mark = exc.problem_mark or exc.context_mark
        loc = _loc(mark, file) if mark is not None else Location(file)
        problem = exc.problem or exc.context or "invalid YAML"
        if "could not determine a constructor" in str(problem):
            problem = "unknown YAML tag"
        if "'\\t'" in str(problem):
            raise DiagramError("invalid YAML: tab characters cannot indent YAML", loc,
                               hint="indent with spaces") from None
        raise DiagramError(f"invalid YAML: {problem}", loc,
                           hint="check indentation, colons and quotes near this place") from None
    except yaml.reader.ReaderError as exc:
        before = text[:exc.position]
        loc = Location(file, before.count("\n") + 1, len(before) - (before.rfind("\n") + 1) + 1)
        raise DiagramError(f"invalid YAML: the character {exc.character!r} (U+{ord(exc.character):04X}) is "
                           "not allowed in a YAML file" if isinstance(exc.character, str) else
                           f"invalid YAML: {exc.reason}", loc,
                           hint="remove the control character; diagrams are plain text") from None
    except yaml.YAMLError as exc:
        raise DiagramError(f"invalid YAML: {exc}", Location(file)) from None
    except RecursionError:  # PyYAML composes recursively: far past the 'nesting' limit, find where
        raise _too_deep(text, file) from None
    finally:
        if loader is not None:
            loader.dispose()


def read_yaml_file(path: Path, shown: str | None = None, require_mapping: bool = False,
                   inspect: Callable[[Any, Callable[[Any], Location]], None] | None = None,
                   warnings: list[DiagramWarning] | None = None) -> Any:
    """Read and parse a YAML file; missing, unreadable, huge or non-UTF-8 files, and anything
    that is not a regular file, give a DiagramError (see `textfile.read_text`). `warnings` as
    for `parse_yaml`."""
    text = read_text(path, shown)
    return parse_yaml(text, shown, require_mapping, inspect, warnings)


def _too_deep(text: str, file: str) -> DiagramError:
    """The located 'nesting' error for a document too deep for PyYAML's recursive composer: the
    event stream (parsed without recursion) shows where the depth passes the limit."""
    limit, depth = limits.get("nesting"), 0
    try:
        for event in yaml.parse(text, Loader=_FastLoader or _Loader):
            if isinstance(event, (yaml.MappingStartEvent, yaml.SequenceStartEvent)):
                depth += 1
                if depth > limit:
                    return DiagramError(f"the document nests deeper than {limit} levels",
                                        _loc(event.start_mark, file), hint=limits.how_to_raise("nesting"))
            elif isinstance(event, (yaml.MappingEndEvent, yaml.SequenceEndEvent)):
                depth -= 1
    except yaml.MarkedYAMLError as exc:  # libyaml stops at 1,000 flow levels itself, with a place
        if exc.problem_mark is not None:
            return DiagramError(f"the document nests deeper than {limit} levels", _loc(exc.problem_mark, file),
                                hint=limits.how_to_raise("nesting"))
    except (yaml.YAMLError, RecursionError):
        pass
    return DiagramError(f"the document nests deeper than {limit} levels", Location(file),
                        hint=limits.how_to_raise("nesting"))
