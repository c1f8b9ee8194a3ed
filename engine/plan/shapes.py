"""Shapes and dtypes of every signal of a flat diagram, inferred from the blocks' ports.

Shapes are found by fixed-point iteration over `Block.infer_shapes` (a feedback loop takes a
block's `fallback_shapes` to start from, and is checked once every input is known); dtypes
follow the ports, an "any" output taking its first input's. A mismatch is a located error at
the wire that brings the wrong shape or dtype in, with a hint.
"""
from __future__ import annotations

from typing import Sequence

from ..base import limits
from ..base.errors import DiagramError
from ..model.block import ShapeError, shape_text
from .elaborate import FlatBlock


def _compat(src: str, dst: str) -> bool:
    if dst == "any" or src == "any" or src == dst:
        return True
    return dst == "float" and src == "int"


def _loop_shape_error(fb: FlatBlock, port: str, assumed: tuple, actual: tuple, shapes: dict,
                      by_path: dict[str, FlatBlock]) -> DiagramError:
    """A loop's output was taken as `assumed` (to break the loop) but is `actual`: point at the
    reference that brings a signal of the actual shape in, found by walking upstream along
    inputs of that shape to the block that makes it (whose own inputs do not have it)."""
    seen, here = {fb.path}, fb
    while True:
        feeds = [(i, ep) for i, ep in enumerate(here.inputs) if shapes.get(ep) == actual]
        step = next(((i, ep) for i, ep in feeds if ep[0] not in seen), None)
        if step is None:
            break
        i, ep = step
        source = by_path[ep[0]]
        if not any(shapes.get(e) == actual for e in source.inputs):  # it makes the shape: entered here
            entry = f"{here.path}.{here.block.input_ports()[i].name}"
            return DiagramError(
                f"'{fb.path}.{port}' was taken to be a {shape_text(assumed)} to break a loop, but the "
                f"{shape_text(actual)} '{ep[0]}.{ep[1]}' reaches it through this input", here.input_locs[i],
                path=entry, hint=f"pick one element before it enters (a Selector or Demux of "
                                 f"'{ep[0]}.{ep[1]}'), or, if the loop is meant to carry a "
                                 f"{shape_text(actual)}, give its Integrator or UnitDelay an 'initial' "
                                 f"of that shape (e.g. {[0] * actual[0] if actual else 0})")
        seen.add(source.path)
        here = source
    return DiagramError(f"output '{port}' was assumed to be a {shape_text(assumed)} to break a loop, but its "
                        f"inputs make it a {shape_text(actual)}", fb.spec.loc, path=fb.path,
                        hint="give the Integrator or UnitDelay in the loop an 'initial' of the loop's shape")


def infer_types(blocks: list[FlatBlock]) -> tuple[dict, dict]:
    """Shapes and dtypes of every output endpoint (flat path, port), by fixed-point iteration;
    reads the blocks and writes nothing into them."""
    shapes: dict[tuple, tuple | None] = {}
    dtypes: dict[tuple, str] = {}
    for fb in blocks:
        for port in fb.block.output_ports():
            shapes[(fb.path, port.name)] = None

    def ins_of(fb: FlatBlock) -> list:
        return [shapes.get(ep) for ep in fb.inputs]

    def set_outs(fb: FlatBlock, outs: Sequence) -> bool:
        changed = False
        ports = fb.block.output_ports()
        if len(outs) != len(ports):
            raise DiagramError(f"internal error: {fb.spec.type}.infer_shapes returned {len(outs)} shapes "
                               f"for {len(ports)} outputs", fb.spec.loc, path=fb.path)
        for port, s in zip(ports, outs):
            key = (fb.path, port.name)
            if s is not None and shapes[key] is None:
                s = tuple(int(v) for v in s)
                if len(s) > 1 or (s and s[0] < 1):
                    raise DiagramError(f"output '{port.name}' would be {shape_text(s)}; signals are scalars "
                                       f"or vectors of 1 or more elements", fb.spec.loc, path=fb.path)
                if s and s[0] > limits.get("signal_size"):
                    raise DiagramError(f"output '{port.name}' would have {s[0]:,} elements, more than "
                                       f"{limits.get('signal_size'):,}", fb.spec.loc, path=fb.path,
                                       hint=limits.how_to_raise("signal_size"))
                shapes[key] = s
                changed = True
        return changed

    def infer(fb: FlatBlock, ins: list) -> list:
        try:
            return fb.block.infer_shapes(ins)
        except ShapeError as exc:
            ports = fb.block.input_ports()
            names = [p.name for p in ports]
            loc = fb.input_locs[names.index(exc.port)] if exc.port in names else fb.spec.loc
            where = f"{fb.path}.{exc.port}" if exc.port else fb.path
            raise DiagramError(exc.message, loc, path=where, hint=exc.hint) from None

    by_path = {fb.path: fb for fb in blocks}
    pending = list(blocks)
    while pending:
        progress = False
        for fb in pending:
            if set_outs(fb, infer(fb, ins_of(fb))):
                progress = True
        pending = [fb for fb in pending if any(shapes[(fb.path, p.name)] is None for p in fb.block.output_ports())]
        if pending and not progress:
            for fb in pending:
                if set_outs(fb, fb.block.fallback_shapes()):
                    progress = True
                    break
            if not progress:
                fb = pending[0]
                raise DiagramError("cannot determine the shape of this block's outputs: its inputs depend "
                                   "on it through a loop", fb.spec.loc, path=fb.path,
                                   hint="give the Integrator or UnitDelay in the loop an 'initial' value of "
                                        "the loop's shape (e.g. [0, 0, 0] for a vector of 3)")
    # final check with every input known: the fixed point must be consistent
    for fb in blocks:
        ins = ins_of(fb)
        ports = fb.block.input_ports()
        for i, (port, s, ep) in enumerate(zip(ports, ins, fb.inputs)):
            if port.shape is not None and tuple(port.shape) != s:
                raise DiagramError(f"input '{port.name}' expects a {shape_text(tuple(port.shape))}, "
                                   f"but '{ep[0]}.{ep[1]}' is a {shape_text(s)}", fb.input_locs[i],
                                   path=f"{fb.path}.{port.name}",
                                   hint="use Mux/Demux/Selector to build or pick elements")
        outs = infer(fb, ins)
        for port, s in zip(fb.block.output_ports(), outs):
            have = shapes[(fb.path, port.name)]
            if s is not None and tuple(s) != have:
                raise _loop_shape_error(fb, port.name, have, tuple(s), shapes, by_path)
    # dtypes (in order of dependence for "any" outputs, by repeated passes)
    for _ in range(len(blocks) + 1):
        changed = False
        for fb in blocks:
            for port in fb.block.output_ports():
                key = (fb.path, port.name)
                if key in dtypes:
                    continue
                if port.dtype != "any":
                    dtypes[key] = port.dtype
                elif fb.spec.type == "Inport":
                    dtypes[key] = fb.model.dtype
                elif fb.inputs and fb.inputs[0] in dtypes:
                    dtypes[key] = dtypes[fb.inputs[0]]
                else:
                    continue
                changed = True
        if not changed:
            break
    for fb in blocks:
        for i, (port, ep) in enumerate(zip(fb.block.input_ports(), fb.inputs)):
            src = dtypes.get(ep, "float")
            if not _compat(src, port.dtype):
                hint = ("make a bool with Compare or Logic" if port.dtype == "bool" else
                        "turn a bool into numbers with Switch (on_true: 1, on_false: 0)")
                raise DiagramError(f"input '{port.name}' expects {port.dtype}, but '{ep[0]}.{ep[1]}' is {src}",
                                   fb.input_locs[i], path=f"{fb.path}.{port.name}", hint=hint)
    return shapes, dtypes
