"""Safe YAML loading that keeps line/column marks and rejects duplicate keys and tags.

Mappings become `LocDict` and sequences `LocList`; both remember where they and
each of their items start, so later errors can point at the exact key or value.
Only the core YAML types (str, int, float, bool, null, map, seq) are accepted:
any other tag (``!!python/object``, ``!!binary``, a custom ``!thing``) is an error. How a plain
scalar is typed (YAML 1.2, and the refusal of forms YAML 1.1 reads otherwise) is
`blockrun.engine.format.yamlcore`'s.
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
from .yamlcore import ALLOWED_SCALAR_TAGS, CORE, CoreLoader, FastCoreLoader, mark_loc, refuse_yaml11, scalar_value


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


_SEPARATOR = re.compile(r"[,\n]")
class _Builder:
    def __init__(self, file: str, loader: CoreLoader, warnings: list[DiagramWarning] | None = None) -> None:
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
                _check_collection_tag(node, CORE + "map", self.file)
                total = sum(self.expanded_size(k) + self.expanded_size(v) for k, v in node.value)
            elif isinstance(node, yaml.SequenceNode):
                _check_collection_tag(node, CORE + "seq", self.file)
                total = sum(self.expanded_size(v) for v in node.value)
            else:
                total = 1
            self.sizes[key] = total
        return self.sizes[key]

    def build(self, node: yaml.Node, depth: int = 0) -> Any:
        if depth > self.max_nesting:
            raise DiagramError(f"the document nests deeper than {self.max_nesting} levels",
                               mark_loc(node.start_mark, self.file), hint=limits.how_to_raise("nesting"))
        key = id(node)
        if key in self.building:  # an alias inside the collection it names: a value that contains itself
            raise DiagramError("a YAML alias (*name) is used inside the collection it names (&name), "
                               "which would contain itself", mark_loc(node.start_mark, self.file),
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
            out.loc, out.key_locs, out.value_locs = mark_loc(node.start_mark, self.file), {}, {}
            self.memo[key] = out
            for knode, vnode in node.value:
                k = self.build(knode, depth + 1)  # a merge key '<<' is refused here
                if isinstance(k, (dict, list)):
                    raise DiagramError("a mapping key must be a plain value",
                                       mark_loc(knode.start_mark, self.file))
                if k in out:
                    first = out.key_locs[k]
                    raise DiagramError(f"duplicate key '{k}' (first defined at line {first.line})",
                                       mark_loc(knode.start_mark, self.file),
                                       hint="each key may appear once in a mapping; remove or rename one")
                out.key_locs[k] = mark_loc(knode.start_mark, self.file)
                out.value_locs[k] = mark_loc(vnode.start_mark, self.file)
                out[k] = self.build(vnode, depth + 1)
            return out
        if isinstance(node, yaml.SequenceNode):
            out = LocList()
            out.loc, out.item_locs = mark_loc(node.start_mark, self.file), []
            self.memo[key] = out
            for item in node.value:
                out.item_locs.append(mark_loc(item.start_mark, self.file))
                out.append(self.build(item, depth + 1))
            return out

    def _scalar_node(self, node: yaml.Node, key: int) -> Any:
        if node.tag not in ALLOWED_SCALAR_TAGS:
            refuse_yaml11(node, self.file)
            raise DiagramError(f"YAML tag '{node.tag}' is not allowed",
                               mark_loc(node.start_mark, self.file),
                               hint="diagrams are plain data: use numbers, strings, lists and mappings "
                                    "(quote a value such as a date to make it a string)")
        value = self.scalar(node)
        self.memo[key] = value
        return value

    def scalar(self, node: yaml.ScalarNode) -> Any:
        """A scalar's value (see `yamlcore.scalar_value`)."""
        return scalar_value(node, self.loader, self.file, self.warnings)


def _check_collection_tag(node: yaml.Node, plain: str, file: str) -> None:
    if node.tag != plain:
        raise DiagramError(f"YAML tag '{node.tag}' is not allowed", mark_loc(node.start_mark, file),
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
    if FastCoreLoader is not None:
        fast = FastCoreLoader(text)
        try:
            return fast, fast.get_single_node()
        except yaml.YAMLError:
            fast.dispose()
            if len(text) > PYTHON_REPARSE_MAX:
                raise
    loader = CoreLoader(text)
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
    that YAML 1.1 readers take for a boolean, see `yamlcore.YAML11_BOOLS`) are appended to `warnings`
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
                               mark_loc(node.start_mark, file), hint=limits.how_to_raise("yaml_values"))
        if require_mapping and not isinstance(node, yaml.MappingNode):
            raise DiagramError("a diagram must be a mapping (key: value lines), not "
                               + ("a list" if isinstance(node, yaml.SequenceNode) else "a single value"),
                               mark_loc(node.start_mark, file), hint="a diagram starts with 'blockrun: 1'")
        if inspect is not None:
            inspect(node, lambda n: mark_loc(n.start_mark, file))
        data = builder.build(node)
        if warnings is not None:
            warnings.extend(found)
        return data
    except yaml.MarkedYAMLError as exc:
        if "maximum nesting depth" in str(exc.problem):  # libyaml's own depth limit, on a big file
            raise _too_deep(text, file) from None
        mark = exc.problem_mark or exc.context_mark
        loc = mark_loc(mark, file) if mark is not None else Location(file)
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
        for event in yaml.parse(text, Loader=FastCoreLoader or CoreLoader):
            if isinstance(event, (yaml.MappingStartEvent, yaml.SequenceStartEvent)):
                depth += 1
                if depth > limit:
                    return DiagramError(f"the document nests deeper than {limit} levels",
                                        mark_loc(event.start_mark, file), hint=limits.how_to_raise("nesting"))
            elif isinstance(event, (yaml.MappingEndEvent, yaml.SequenceEndEvent)):
                depth -= 1
    except yaml.MarkedYAMLError as exc:  # libyaml stops at 1,000 flow levels itself, with a place
        if exc.problem_mark is not None:
            return DiagramError(f"the document nests deeper than {limit} levels", mark_loc(exc.problem_mark, file),
                                hint=limits.how_to_raise("nesting"))
    except (yaml.YAMLError, RecursionError):
        pass
    return DiagramError(f"the document nests deeper than {limit} levels", Location(file),
                        hint=limits.how_to_raise("nesting"))
