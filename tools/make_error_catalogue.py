#!/usr/bin/env python3
"""Write docs/errors.md: every error a user can get, with an example, the message and the fix.

    python tools/make_error_catalogue.py            # (re)write docs/errors.md
    python tools/make_error_catalogue.py --check    # exit 1 if docs/errors.md is not up to date

The examples are the bad-diagram catalogue, tests/diagrams/bad/*.yaml (each run through
``blockrun validate``; the case file is shown as it is, its header comments included, so line
numbers match), plus the command-line and runtime examples defined in EXAMPLES below (written
to a temporary folder and run there). Every message in the document is what the engine printed
when this script ran; tests/engine/test_error_catalogue_doc.py checks that it still prints it.

In the messages, the absolute path of the folder a command ran in is written ``<dir>``, and
argparse's usage lines (which list every option, and change whenever one is added) are
shortened to ``usage: blockrun CMD ...``.
"""
from __future__ import annotations

import argparse
import io
import os
import re
import shlex
import subprocess
import sys
import tempfile
from contextlib import redirect_stderr, redirect_stdout
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BAD = ROOT / "tests" / "diagrams" / "bad"
DOC = ROOT / "docs" / "errors.md"
DIRECTIVES = ("expect", "line", "hint", "reject", "file", "run")
COLUMNS = "80"

GROUPS = [
    ("yaml", "YAML and file",
     "The file must be UTF-8 text holding one YAML document of plain data: mappings, lists, "
     "numbers, strings, true/false and null. Tags, merge keys and anchors that expand to huge "
     "documents are refused before anything is evaluated."),
    ("structure", "Diagram structure",
     "The top level of a diagram is a mapping with `blockrun: 1`, `blocks`, and optionally "
     "`name`, `description`, `params`, `simulation` and `record`; unknown keys are errors."),
    ("names", "Names",
     "Every name a diagram gives (blocks, ports, params, record columns, the diagram and its plots) "
     "follows one rule, because names end up in references, generated code, CSV headers, DOT and "
     "Mermaid text and file names: identifiers for blocks, ports and params; ASCII letters, digits, "
     "`_`, `.` and `-` for columns and file names, never starting with `.` or `-`. The rule is in "
     "[the format reference](format.md#names); each message shows a safe spelling."),
    ("blocks", "Blocks and parameters",
     "Each block is `name: {type: TypeName, <parameters>, inputs: ...}`. `blockrun blocks` "
     "lists the types and `blockrun blocks TYPE` the parameters of one."),
    ("refs", "References and ports",
     "A signal reference is `block` (its only output), `block.port`, or `sub.block.port` into a "
     "subsystem. Every input port must be connected."),
    ("expr", "Expressions",
     "Numeric parameters and params may be expressions: numbers, params, `+ - * / ** %`, `pi`, "
     "`e` and the listed functions. They are evaluated by a restricted evaluator, never `eval`."),
    ("shapes", "Shapes and types",
     "Signals are scalars or vectors, float or bool; shapes and types are checked at compile time."),
    ("loops", "Loops, sample times and the simulation settings",
     "A feedback loop needs a block without direct feedthrough (Integrator, UnitDelay); sample "
     "times are whole multiples of the base step `dt`."),
    ("subsystems", "Subsystems",
     "A subsystem is `{type: Subsystem, diagram: file.yaml or an inline diagram, params: {...}}`; "
     "its Inport and Outport blocks are its ports. Errors inside a subsystem file point into that "
     "file."),
    ("fmu", "FMU blocks",
     "The `FMU` block runs a co-simulation FMU through FMPy ([Importing FMUs into a diagram]"
     "(fmi.md#importing-fmus-into-a-diagram)); its file and its `params` are checked when the diagram "
     "is loaded and compiled."),
    ("cli", "Command line", "Errors in the arguments of `blockrun`; they exit with status 2 too. "
     "tests/engine/test_cli_catalogue.py has a bad-value case for every option of every command."),
    ("limits", "Resource limits", "A diagram that would take too much time or memory is refused before "
     "the work starts; the limits, their defaults and how to raise them are in [Resource limits](limits.md)."),
    ("runtime", "Runtime faults",
     "A numeric fault while stepping (NaN, an infinite value) stops the run with exit status 1. "
     "It names the block, the port, the time and the step, and the samples recorded so far are "
     "still written."),
]
GROUP_TITLES = {key: title for key, title, _ in GROUPS}

# case name -> (group, fix). The case file's own comment lines (other than its '# expect:'
# header) are its explanation; the fix says what to change.
CASES: dict[str, tuple[str, str]] = {
    # YAML and file
    "yaml_syntax": ("yaml", "Close the bracket: `value: [1, 2]`. The position is where the parser noticed "
                            "the problem, often just after the real mistake."),
    "tab_indent": ("yaml", "Indent with spaces; YAML does not allow tabs for indentation."),
    "multiple_documents": ("yaml", "Keep one diagram per file: remove the `---` and what follows, or "
                                   "move it to its own file."),
    "empty": ("yaml", "Write a diagram: at least `blockrun: 1` and a `blocks` section."),
    "not_utf8": ("yaml", "Save the file as UTF-8 (the byte number says where the first invalid byte is)."),
    "top_level_list": ("yaml", "Write the diagram as `key: value` lines, without the leading `- `."),
    "top_level_scalar": ("yaml", "A diagram is a mapping: start with `blockrun: 1`."),
    "binary_tag": ("yaml", "Remove the tag; write the value as a plain string or number."),
    "custom_tag": ("yaml", "Remove the tag (`!foo`); diagrams are plain data."),
    "custom_tag_on_mapping": ("yaml", "Remove the tag (`!block`) in front of the mapping."),
    "python_tag": ("yaml", "Remove the tag. Python tags are never constructed, so nothing ran."),
    "yaml_date": ("yaml", "Quote the value (`description: \"2024-01-01\"`) to make it a string."),
    "merge_key": ("yaml", "Write the keys out in each block, or put the shared values in `params`."),
    "yaml_alias_bomb": ("yaml", "Do not multiply data with anchors and aliases; write the values out "
                                "or compute them with an expression."),
    "duplicate_top_key": ("yaml", "Keep one `name:`; a key may appear once in a mapping."),
    "duplicate_block_name": ("yaml", "Give each block its own name."),
    "duplicate_param_key": ("yaml", "Keep one value for the parameter."),
    "yaml_yes_is_a_string": ("yaml", "Write a number (`1.0`) or `true`/`false` where a boolean is "
                                     "meant; `yes`, `no`, `on` and `off` are strings in YAML 1.2."),
    # diagram structure
    "missing_version": ("structure", "Add `blockrun: 1` as the first line."),
    "wrong_version": ("structure", "Write `blockrun: 1`; this blockrun reads format version 1."),
    "unknown_top_key": ("structure", "Fix the spelling (`blocks`); the hint names the nearest known key."),
    "missing_blocks": ("structure", "Add a `blocks:` section with at least one block."),
    "blocks_is_a_list": ("structure", "Write `blocks` as a mapping from block names to blocks: "
                                      "`c: {type: Constant, value: 1.0}`, without `- `."),
    "block_is_empty": ("structure", "Give the block a body: `c: {type: Constant, value: 1.0}`."),
    "block_not_a_mapping": ("structure", "Write the block as a mapping: `c: {type: Constant}`."),
    "block_without_type": ("structure", "Add `type: <BlockType>` to the block."),
    "block_name_dot": ("names", "Use letters, digits and `_` in block names (`a_b`); a dot separates "
                                    "a block from its port in references."),
    "block_name_space": ("names", "Use `_` instead of the space: `my_block`."),
    "diagram_name_invalid": ("names", "Use letters, digits, `_`, `-` and `.` in the name "
                                          "(`bad_name`); it names the output folder."),
    "unknown_simulation_key": ("structure", "Fix the key: `simulation` takes `t_end`, `dt` and `solver`."),
    "param_name_underscore": ("names", "Rename the param so that it starts with a letter."),
    "param_boolean_value": ("structure", "Give the param a number, an expression string or a list."),
    "record_duplicate_column": ("structure", "Give each record column its own name, e.g. "
                                             "`record: {g1: g, g2: g}`."),
    # names (engine/base/names.py)
    "block_name_trailing_newline": ("names", "Remove the line break (a quoted key such as `\"c\\n\"` "
                                             "carries it): `c`."),
    "block_name_bidi": ("names", "Remove the invisible bidirectional-control character; it makes a "
                                 "name display differently from what it is."),
    "block_name_non_ascii": ("names", "Spell the name in ASCII letters (`theta`)."),
    "param_name_trailing_newline": ("names", "Remove the line break from the param name: `k`."),
    "input_port_name_control": ("names", "Name the port as its block does (`in`); `blockrun blocks "
                                         "TYPE` lists the ports."),
    "record_column_carriage_return": ("names", "Remove the carriage return; it would split the CSV "
                                               "header line."),
    "record_column_formula": ("names", "Start the column name with a letter, a digit or `_`: "
                                       "spreadsheets run a cell that starts with `=`, `+`, `-` or `@` "
                                       "as a formula."),
    "record_column_leading_minus": ("names", "Start the column name with a letter, a digit or `_`: `x`."),
    "record_column_bidi": ("names", "Remove the bidirectional-control character (U+202E turns "
                                    "'x\u202egnp.exe' into what looks like 'xexe.png')."),
    "diagram_name_dotdot": ("names", "Give the diagram a name (`flight`): `..` would make the output "
                                     "folder `out/..`, the current folder."),
    "diagram_name_separator": ("names", "Give a name without `/`: the name is one folder inside "
                                        "`out/`. To write elsewhere, pass `--out DIR`."),
    "diagram_name_backslash": ("names", "Give a name without `\\` (a separator on Windows)."),
    "diagram_name_nul": ("names", "Remove the NUL character (`\\0`)."),
    "diagram_name_device": ("names", "Choose another name: Windows cannot create a file or folder "
                                     "called CON, PRN, AUX, NUL, COM1-9 or LPT1-9, with any extension."),
    "diagram_name_option": ("names", "Start the name with a letter, a digit or `_`: a folder called "
                                     "`-rf` is read as an option by many commands."),
    "plot_name_separator": ("names", "Give the figure a name without `/`: it is one file in the run's "
                                     "folder (`position` -> `position.png`)."),
    "plot_name_hidden": ("names", "Start the figure name with a letter, a digit or `_`."),
    "expression_non_ascii": ("expr", "Write names in ASCII (`k`): Python would read the full-width "
                                     "`ｋ` as the param `k`, and `θ` as a name no param can have."),
    # blocks and parameters
    "unknown_block_type": ("blocks", "Fix the type name (`Gain`); `blockrun blocks` lists the types."),
    "unknown_block_param": ("blocks", "Fix the parameter name; `blockrun blocks Gain` lists a block's "
                                      "parameters."),
    "param_boolean_for_number": ("blocks", "Give a number (`1.0`), not `true`/`false`."),
    "param_wrong_type": ("blocks", "Give a number or a valid expression (`2 * k`); strings in numeric "
                                   "parameters are read as expressions."),
    "mux_fractional_n": ("blocks", "Give a whole number: `n: 2`."),
    "selector_fractional_index": ("blocks", "Use whole, 0-based indices: `indices: [0, 1]`."),
    "saturation_lower_above_upper": ("blocks", "Swap the limits so that `lower <= upper`."),
    "sum_bad_signs": ("blocks", "Write one `+` or `-` per input: `signs: \"+-\"`."),
    "transfer_function_improper": ("blocks", "Make the denominator's degree at least the numerator's "
                                             "(e.g. add a fast pole); an improper transfer function "
                                             "cannot be simulated."),
    "inputs_on_source": ("blocks", "Remove `inputs` from the source block."),
    "inputs_wrong_kind": ("blocks", "Write `inputs: [c]` (a list of references) or `inputs: {in: c}`."),
    "too_many_inputs": ("blocks", "Give one reference per input port; the block's parameters (Sum's "
                                  "`signs`, Mux's `n`) set how many ports it has."),
    # references and ports
    "unknown_reference": ("refs", "Fix the block name in the reference (`c`)."),
    "unknown_output_port": ("refs", "Fix the port name (`c.out`); `blockrun blocks TYPE` lists a "
                                    "block's outputs."),
    "unknown_input_port": ("refs", "Use the block's input port names as keys of `inputs` (`in: c`)."),
    "ambiguous_multi_output": ("refs", "Name the output: `d.out1`."),
    "reference_not_a_string": ("refs", "Write a block name, optionally with `.port`: `inputs: [c]`."),
    "reference_to_outport": ("refs", "Connect the signal that feeds the Outport (`c`), not the Outport."),
    "reference_too_many_parts": ("refs", "Write `c` or `c.out`; `a.b.c` is for a block inside a "
                                         "subsystem."),
    "record_unknown_signal": ("refs", "Fix the reference in `record` (`g`)."),
    "terminator_has_no_output": ("refs", "Take the signal from the block before the Terminator (`c`)."),
    "unconnected_input": ("refs", "Add `inputs: [<signal>]` with one reference per input port."),
    "missing_input_list": ("refs", "Give a reference for every input port: `inputs: [c, c]`."),
    "missing_input_map": ("refs", "Add the missing port to the mapping: `inputs: {in1: c, in2: c}`."),
    # expressions
    "expression_syntax": ("expr", "Fix the expression (`2 * (3 + 1)`)."),
    "expression_unknown_name": ("expr", "Fix the name (`w`) or add it to `params`."),
    "expression_wrong_arity": ("expr", "Call the function with the number of arguments it takes: `sin(1)`."),
    "expression_attribute": ("expr", "Expressions are numeric: use names and functions (`pi`), not `.`."),
    "expression_import": ("expr", "Only the listed functions can be called; nothing was executed."),
    "expression_lambda": ("expr", "Write the value itself (`1`); lambdas and other Python are not "
                                  "expressions."),
    "expression_overflow": ("expr", "Keep values within the range of a double (about 1.8e308)."),
    "expression_string_constant": ("expr", "Write a number or an expression; quoted text inside an "
                                           "expression is not a value."),
    "param_unknown_name": ("expr", "Fix the name (`zeta`); params may use params defined anywhere in "
                                   "the same `params` section."),
    "param_cycle": ("expr", "Give one of the params a value that does not depend on the others."),
    "param_division_by_zero": ("expr", "Change the params so that the divisor is not zero."),
    "dt_bad_expression": ("expr", "Fix the name (`step`); `simulation` values may use the params."),
    # shapes and types
    "shape_mismatch_sum": ("shapes", "Make the vectors the same length, or pick elements with Selector "
                                     "or Demux first."),
    "shape_mismatch_gain_vector": ("shapes", "Give a gain per element (`[1.0, 2.0, 3.0]`) or a scalar gain."),
    "integrator_initial_shape": ("shapes", "Give `initial` the input's shape: `[0.0, 0.0, 0.0]`."),
    "demux_sizes_mismatch": ("shapes", "Make `sizes` add up to the input's length: `sizes: [1, 2]`."),
    "selector_on_scalar": ("shapes", "Select from a vector; a scalar needs no Selector."),
    "selector_out_of_range": ("shapes", "Use an index from 0 to length - 1: `indices: 2`."),
    "type_mismatch_bool_into_float": ("shapes", "Turn the bool into numbers with Switch "
                                                "(`on_true: 1.0, on_false: 0.0`)."),
    "type_mismatch_float_into_logic": ("shapes", "Make a bool from the number with Compare, e.g. "
                                                 "`{type: Compare, op: \">\", constant: 0.5}`."),
    # loops, sample times, simulation settings
    "algebraic_loop": ("loops", "Break the loop with a UnitDelay or an Integrator; their inputs have no "
                                "direct feedthrough."),
    "sample_time_negative": ("loops", "Give a positive sample time, or -1 for the base step."),
    "sample_time_not_multiple": ("loops", "Use a whole multiple of `dt` (0.001, 0.002, ...) or change `dt`."),
    "negative_dt": ("loops", "Give a positive step: `dt: 1.0e-3`."),
    "negative_t_end": ("loops", "Give an end time >= 0."),
    "dt_not_finite": ("loops", "Give a finite number: `dt: 1.0e-3`."),
    "too_many_steps": ("loops", "Increase `dt` or shorten `t_end`."),
    "unknown_solver": ("loops", "Use `euler`, `heun` or `rk4`."),
    # subsystems
    "missing_subsystem_file": ("subsystems", "Fix the path; it is relative to the file that names it."),
    "subsystem_diagram_is_directory": ("subsystems", "Name a diagram file, not a folder: "
                                                     "`diagram: sub/gain_sub.yaml`."),
    "subsystem_no_diagram": ("subsystems", "Add `diagram: path.yaml` or an inline diagram."),
    "subsystem_error_inside": ("subsystems", "Fix the error in the subsystem file (here the type `Gain`)."),
    "subsystem_inline_error": ("subsystems", "Fix the expression, or give the inline diagram a `params` "
                                             "section with `kk`."),
    "subsystem_outport_unconnected": ("subsystems", "Connect the subsystem's Outport: "
                                                    "`y: {type: Outport, inputs: [u]}`."),
    "subsystem_override_bad_expression": ("subsystems", "Fix the name (`q`); an override is evaluated "
                                                        "among the including diagram's params."),
    "subsystem_unknown_block_param": ("subsystems", "Put the value in the subsystem's "
                                                    "`params: {k: 3.0}`, which overrides its own params."),
    "subsystem_unknown_output": ("subsystems", "Use one of the subsystem's Outports (`s.y`)."),
    "subsystem_unknown_param": ("subsystems", "Override only params the subsystem declares (`k`)."),
    "subsystem_wrong_input_count": ("subsystems", "Give one input per Inport of the subsystem."),
    "recursive_a": ("subsystems", "Remove the include that closes the circle; a subsystem cannot "
                                  "contain itself."),
    "recursive_self": ("subsystems", "A diagram cannot include itself; use another file."),
}

# Fallback for cases added after this table: the group from the name.
PREFIX_GROUPS = [("yaml_", "yaml"), ("expression_", "expr"), ("param_", "expr"), ("subsystem_", "subsystems"),
                 ("recursive_", "subsystems"), ("shape_", "shapes"), ("type_", "shapes"),
                 ("sample_time", "loops"), ("unknown_", "refs"), ("reference_", "refs"),
                 ("missing_input", "refs")]


@dataclass
class Example:
    """A command-line or runtime example: files written to a fresh folder, then commands run there."""

    group: str
    title: str
    text: str                      # explanation
    files: dict[str, str]          # name -> content (written before any example runs)
    commands: list[str]            # '[NAME=VALUE ...] blockrun ...' command lines (variables for it)
    fix: str


OSC = """\
blockrun: 1
name: osc
params:
  w: 2.0
simulation: {t_end: 1.0, dt: 1.0e-3}
blocks:
  x:  {type: Integrator, initial: 1.0, inputs: [v]}
  v:  {type: Integrator, initial: 0.0, inputs: [kx]}
  kx: {type: Gain, gain: -w**2, inputs: [x]}
record:
  x: x
"""

CART = """\
blockrun: 1
name: cart
params: {m: 2.0, c: 0.5}
simulation: {t_end: 1.0, dt: 1.0e-2}
blocks:
  force: {type: Inport}
  friction: {type: Gain, gain: -c, inputs: [v]}
  net: {type: Sum, signs: "++", inputs: [force, friction]}
  accel: {type: Gain, gain: 1 / m, inputs: [net]}
  v: {type: Integrator, inputs: [accel]}
  x: {type: Integrator, inputs: [v]}
record:
  x: x
"""


def _plant(name: str, path: str, extra: str = "") -> dict[str, str]:
    """A diagram `name`.yaml with an FMU block of `path` (and an `extra` line of its params)."""
    return {f"{name}.yaml": f"""\
blockrun: 1
name: {name}
simulation: {{t_end: 2.0, dt: 1.0e-2}}
blocks:
  push: {{type: Constant, value: 1.0}}
  plant:
    type: FMU
    path: {path}{extra}
    inputs: [push]
record:
  x: plant.x
"""}


UNSTABLE = """\
blockrun: 1
name: unstable
simulation: {t_end: 2.0, dt: 1.0e-3}
blocks:
  f: {type: Inport}
  x: {type: Integrator, initial: 1.0, inputs: [v]}
  v: {type: Integrator, inputs: [s]}
  kx: {type: Gain, gain: 1.0e6, inputs: [x]}
  s: {type: Sum, signs: "++", inputs: [kx, f]}
record:
  x: x
"""

FMU_EXAMPLES = [
    Example("fmu", "An FMU file that does not exist",
            "`path` is relative to the file of the diagram that names it.",
            _plant("plant_missing", "cart_model.fmu"), ["blockrun validate plant_missing.yaml"],
            "Fix the path, or export the FMU first (`blockrun export fmu cart.yaml -o cart_model.fmu`)."),
    Example("fmu", "A file that is not an FMU", "",
            {"notes.fmu": "some notes\n", **_plant("plant_notes", "notes.fmu")},
            ["blockrun validate plant_notes.yaml"],
            "Give the path of an FMU: a zip archive with a `modelDescription.xml`."),
    Example("fmu", "A parameter the FMU does not have",
            "The names in `params` are the FMU's parameters (causality `parameter`, variability `fixed` "
            "or `tunable`).", {"cart.yaml": CART, **_plant("plant_param", "cart.fmu", "\n    params: {cc: 1.0}")},
            ["blockrun export fmu cart.yaml -o cart.fmu --quiet", "blockrun validate plant_param.yaml"],
            "Use one of the FMU's parameters (`c`); the hint names the nearest, or lists them."),
    Example("fmu", "A parameter value the FMU refuses",
            "The params are set before the FMU's initialisation, when the diagram is compiled; the "
            "message quotes the FMU's log. This blockrun FMU has `m` compiled into its code.",
            _plant("plant_refused", "cart.fmu", "\n    params: {m: 3.0}"), ["blockrun validate plant_refused.yaml"],
            "Give a value the FMU accepts; for a blockrun FMU, export it again with `--set m=3`."),
    Example("runtime", "An FMU whose communication step fails",
            "When `fmi2DoStep` fails the run stops, quoting the FMU's log and the time; the samples "
            "recorded before are kept.",
            {"unstable.yaml": UNSTABLE, **_plant("plant_unstable", "unstable.fmu")},
            ["blockrun export fmu unstable.yaml -o unstable.fmu --quiet",
             "blockrun run plant_unstable.yaml --out out/unstable"],
            "Fix the model inside the FMU (here an unstable loop); run its diagram with blockrun to find "
            "the block."),
]

EXAMPLES = [
    Example("cli", "A param that the diagram does not have",
            "`--set NAME=VALUE` overrides a top-level param; the name must be one of the diagram's.",
            {"osc.yaml": OSC}, ["blockrun validate osc.yaml --set ww=3"],
            "Use a param of the diagram (`--set w=3`); the hint names the nearest one."),
    Example("cli", "A block parameter that the block does not have",
            "`--set block.param=VALUE` overrides one block's parameter.",
            {}, ["blockrun validate osc.yaml --set kx.gian=-4"],
            "Use the block's parameter name (`--set kx.gain=-4`)."),
    Example("cli", "An override for a block that does not exist", "", {},
            ["blockrun validate osc.yaml --set kk.gain=-4"],
            "Use a block name of the diagram; subsystem blocks are `sub.block.param`."),
    Example("cli", "An override without a value", "", {}, ["blockrun validate osc.yaml --set w"],
            "Write `NAME=VALUE`: `--set w=3`."),
    Example("cli", "A time that is not a number",
            "`--t-end` and `--dt` take a number or a constant expression such as `1/200`.", {},
            ["blockrun run osc.yaml --t-end 10s"], "Give the number alone, in seconds: `--t-end 10`."),
    Example("cli", "A step that is not positive", "", {}, ["blockrun validate osc.yaml --dt 0"],
            "Give a positive step: `--dt 1e-3`."),
    Example("cli", "An output folder that cannot be created", "", {"notes.txt": "some notes\n"},
            ["blockrun run osc.yaml --out notes.txt"],
            "Give `--out` a folder path (it is created if needed), not an existing file."),
    Example("cli", "An output folder that holds files blockrun did not write",
            "A run replaces its output folder as a whole, so that it describes exactly one run; it "
            "does not delete what it did not write (anything but `run.json`, `signals.*`, "
            "`summary.csv`, `summary.parquet`, `instances/`, `traces/` and figures).",
            {"results/notes.txt": "my notes\n"},
            ["blockrun run osc.yaml --out results"],
            "Keep your files outside the output folder, or give another `--out`."),
    Example("cli", "Each instance's figures of a batch whose traces are in the dataset only",
            "With `--keep-traces`, a batch of more than 20 instances keeps its traces only in the "
            "`traces/` Parquet dataset ([Scale](scale.md#what-a-batch-writes)): there is no "
            "`instances/NNN/` folder for `blockrun plot --each` to draw into.", {},
            ["blockrun run osc.yaml --t-end 0.01 --sweep w=" + ",".join(str(1 + i / 10) for i in range(21))
             + " --keep-traces --out big --quiet", "blockrun plot big --each"],
            "Give `--out DIR`: each instance's figures go into `DIR/NNN/`. `blockrun plot big` (without "
            "`--each`) draws every instance in the same panels into the folder."),
    Example("cli", "A diagram file that does not exist", "", {}, ["blockrun validate osc2.yaml"],
            "Check the path; it is relative to the current folder."),
    Example("cli", "An unknown block type in `blockrun blocks`", "", {}, ["blockrun blocks Gian"],
            "Use a type name from `blockrun blocks`."),
    Example("cli", "An unknown solver",
            "Choices are checked by the argument parser; like every usage error it is one line and "
            "exit code 2.", {},
            ["blockrun run osc.yaml --solver rk5"], "Use `euler`, `heun` or `rk4`."),
    Example("cli", "A backend variable that names no backend",
            "`BLOCKRUN_BACKEND` sets `blockrun run`'s backend when `--backend` is not given "
            "([Execution semantics](semantics.md#backends)); its value is checked like `--backend`'s, "
            "before anything runs.", {},
            ["BLOCKRUN_BACKEND=gpu blockrun run osc.yaml"],
            "Set it to `auto` (the default), `fused`, `numba`, `c` or `interpreted`, or unset it; "
            "`--backend` overrides it."),
    Example("cli", "An option the command does not have", "", {},
            ["blockrun run osc.yaml --t_end 5"], "Check the spelling with `blockrun run --help` "
            "(options use dashes: `--t-end`)."),
    Example("cli", "An edit that names a port the block does not have",
            "`blockrun edit DIAGRAM --apply EDITS.json` ([the editor](editor.md)) checks each operation "
            "before anything is written; a bad one is located in the edits file and named by its number, "
            "counted from 1.",
            {"edits.json": '[\n  {"op": "set", "path": "params.w", "value": "3.0"},\n'
                           '  {"op": "connect", "from": "x", "to": "kx.x"}\n]\n'},
            ["blockrun edit osc.yaml --apply edits.json"],
            "Use a port the block has (the hint lists them, or names the nearest); `blockrun blocks TYPE` "
            "lists a type's ports."),
    Example("cli", "An edit whose result does not validate",
            "The edited diagram is validated as `blockrun validate` does; an invalid result is not saved.",
            {"unwire.json": '[{"op": "disconnect", "to": "x"}]\n'},
            ["blockrun edit osc.yaml --apply unwire.json"],
            "Add the edits that make it whole (here a `connect` to `x`) to the same list, or save it as it "
            "is with `--allow-invalid`."),
    Example("cli", "A rename inside a subsystem file that another diagram uses",
            "A rename follows every reference to the block in the diagram being edited. Other diagrams "
            "in its folder tree that use the same subsystem file and refer to the block would break, so "
            "the rename is refused, naming them, unless the op says what to do with them.",
            {"scaled.yaml": "blockrun: 1\nblocks:\n  u: {type: Inport}\n  k: {type: Gain, gain: 2.0, inputs: [u]}\n"
                            "  y: {type: Outport, inputs: [k]}\n",
             "top.yaml": "blockrun: 1\nblocks:\n  c: {type: Constant, value: 1.0}\n"
                         "  s: {type: Subsystem, diagram: scaled.yaml, inputs: [c]}\nrecord: {y: s.y}\n",
             "other.yaml": "blockrun: 1\nblocks:\n  c: {type: Constant, value: 3.0}\n"
                           "  s: {type: Subsystem, diagram: scaled.yaml, inputs: [c]}\nrecord: {out: s.y}\n",
             "rename.json": '[{"op": "rename_block", "name": "s/y", "new": "out"}]\n'},
            ["blockrun edit top.yaml --apply rename.json"],
            'Add `"others": "update"` to the op to rename the references there too (saved with the rest), '
            'or `"others": "leave"` to rename here only (the other diagrams then no longer validate).'),
    Example("cli", "A delete inside a subsystem file that another diagram uses",
            "A delete takes every reference to the block in the diagram being edited with it (its wires, "
            "its record columns and their plots). Other diagrams in its folder tree that use the same "
            "subsystem file and refer to the block would break, so the delete is refused, naming them, "
            "unless the op says what to do with them.",
            {"gain2.yaml": "blockrun: 1\nblocks:\n  u: {type: Inport}\n  k: {type: Gain, gain: 2.0, inputs: [u]}\n"
                            "  y: {type: Outport, inputs: [k]}\n  y2: {type: Outport, inputs: [u]}\n",
             "main.yaml": "blockrun: 1\nblocks:\n  c: {type: Constant, value: 1.0}\n"
                         "  s: {type: Subsystem, diagram: gain2.yaml, inputs: [c]}\nrecord: {y: s.y}\n",
             "second.yaml": "blockrun: 1\nblocks:\n  c: {type: Constant, value: 3.0}\n"
                           "  s: {type: Subsystem, diagram: gain2.yaml, inputs: [c]}\nrecord: {y2: s.y2}\n",
             "delete.json": '[{"op": "delete_block", "name": "s/y2"}]\n'},
            ["blockrun edit main.yaml --apply delete.json"],
            'Add `"others": "update"` to the op to delete their references too (their record columns of it '
            'removed, their wires from it disconnected; saved with the rest), or `"others": "leave"` to '
            'delete here only (the other diagrams then no longer validate).'),
    Example("limits", "A resource limit",
            "Every limit ([Resource limits](limits.md)) says which limit was hit and how to raise it; "
            "here `--limit blocks=2` lowers one to show the message.", {},
            ["blockrun validate osc.yaml --limit blocks=2"],
            "If you trust the file, raise the limit: `--limit blocks=N` or `BLOCKRUN_LIMIT_BLOCKS=N`."),
    Example("limits", "The recorded output would be too large",
            "Before a run starts, the size of what it records is estimated (rows x columns x instances x "
            "bytes per value) and checked against the `output_bytes` limit (2 GB).", {},
            ["blockrun run osc.yaml --t-end 1e6"],
            "Record every K-th step (`--record-every K`; the hint gives the smallest K that fits), record "
            "fewer signals, or pass `--force`."),
    Example("limits", "An unknown limit", "", {}, ["blockrun validate osc.yaml --limit blcks=20000"],
            "Use a limit name from [Resource limits](limits.md); the hint names the nearest."),
    Example("runtime", "NaN: the square root of a negative number",
            "Sqrt of a negative input is NaN; the run stops at the first step whose output is not a "
            "number, before recording it.",
            {"sqrt_negative.yaml": """\
blockrun: 1
name: sqrt_negative
simulation: {t_end: 2.0, dt: 1.0e-2}
blocks:
  t: {type: Clock}
  x: {type: Bias, bias: -1.0, inputs: [t]}
  r: {type: Sqrt, inputs: [x]}
record:
  r: r
"""}, ["blockrun run sqrt_negative.yaml --out out/sqrt"],
            "Keep the input in the block's domain (a Saturation with `lower: 0.0` in front, if "
            "clipping is what the model means), or fix the model that drives it negative."),
    Example("runtime", "An infinite value: division by zero", "",
            {"divide_by_zero.yaml": """\
blockrun: 1
name: divide_by_zero
simulation: {t_end: 1.0, dt: 1.0e-2}
blocks:
  one: {type: Constant, value: 1.0}
  t: {type: Clock}
  q: {type: Product, ops: "*/", inputs: [one, t]}
record:
  q: q
"""}, ["blockrun run divide_by_zero.yaml --out out/divide"],
            "Make sure the divisor cannot be zero (here the clock at t = 0), e.g. add a Bias."),
    Example("runtime", "An infinite value: a state that grows without bound",
            "An unstable loop (or a step too large for the solver) overflows to infinity; the "
            "samples recorded before are kept.",
            {"blow_up.yaml": """\
blockrun: 1
name: blow_up
simulation: {t_end: 10.0, dt: 1.0e-2, solver: euler}
blocks:
  x: {type: Integrator, initial: 1.0, inputs: [k]}
  k: {type: Gain, gain: 1.0e4, inputs: [x]}
record:
  x: x
"""}, ["blockrun run blow_up.yaml --out out/blow_up"],
            "Check the signs and gains of the loop; if the system is stable, use a smaller `dt` or a "
            "higher-order solver."),
    Example("runtime", "NaN: a value outside a function's domain", "",
            {"asin_domain.yaml": """\
blockrun: 1
name: asin_domain
simulation: {t_end: 2.0, dt: 1.0e-2}
blocks:
  t: {type: Clock}
  a: {type: Asin, inputs: [t]}
record:
  a: a
"""}, ["blockrun run asin_domain.yaml --out out/asin"],
            "Keep the input of Asin/Acos within [-1, 1] (a Saturation in front, if that is what "
            "the model means)."),
]


# -- running ------------------------------------------------------------------------------------------


USAGE = re.compile(r"^usage: (blockrun(?: [a-z]+)?) .*?(?=^\1: error: )", re.M | re.S)


def normalize(text: str, folder: Path) -> str:
    """The folder's absolute path as <dir>; argparse's usage lines (which list every option)
    shortened to 'usage: blockrun CMD ...'."""
    for p in {str(folder.resolve()), str(folder)}:
        text = text.replace(p + os.sep, "<dir>/").replace(p, "<dir>")
    return USAGE.sub(lambda m: f"usage: {m.group(1)} ...\n", text)


ASSIGNMENT = re.compile(r"^[A-Z][A-Z0-9_]*=")
#: The environment every command runs in, as the test suite's (tests/conftest.py): the fused backend.
ENVIRONMENT = {"BLOCKRUN_BACKEND": "fused"}


def run_blockrun(command: str, folder: Path, subprocess_only: bool = False) -> tuple[int, str]:
    """Run '[NAME=VALUE ...] blockrun ARGS' in `folder` (the variables set for it); returns (exit
    code, stdout + stderr, normalized)."""
    argv = shlex.split(command)
    env_vars = dict(ENVIRONMENT)
    while argv and ASSIGNMENT.match(argv[0]):
        name, _, value = argv.pop(0).partition("=")
        env_vars[name] = value
    assert argv[0] == "blockrun", command
    saved = {name: os.environ.get(name) for name in env_vars}
    os.environ.update(env_vars)
    try:
        return _run_blockrun(argv, folder, subprocess_only)
    finally:
        for name, value in saved.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value


def _run_blockrun(argv: list[str], folder: Path, subprocess_only: bool) -> tuple[int, str]:
    if subprocess_only:
        env = dict(os.environ, COLUMNS=COLUMNS, PYTHONIOENCODING="utf-8")
        r = subprocess.run([sys.executable, "-m", "blockrun.engine.app.cli", *argv[1:]], cwd=folder, env=env,
                           capture_output=True, text=True, timeout=60)
        return r.returncode, normalize(r.stdout + r.stderr, folder)
    from blockrun.engine.app.cli import main
    out, err = io.StringIO(), io.StringIO()
    old_cwd, old_columns = os.getcwd(), os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = COLUMNS
    os.chdir(folder)
    try:
        with redirect_stdout(out), redirect_stderr(err):
            try:
                code = main(argv[1:])
            except SystemExit as exc:  # argparse
                code = exc.code if isinstance(exc.code, int) else 2
    finally:
        os.chdir(old_cwd)
        if old_columns is None:
            os.environ.pop("COLUMNS", None)
        else:
            os.environ["COLUMNS"] = old_columns
    return code, normalize(out.getvalue() + err.getvalue(), folder)


def case_header(path: Path) -> tuple[list[str], bool]:
    """The case's explanation (comment lines that are not directives) and whether it runs only in
    a child process."""
    notes, child = [], False
    for raw in path.read_bytes().decode("utf-8", "replace").splitlines():
        if not raw.startswith("#"):
            break
        body = raw[1:].strip()
        key, sep, value = body.partition(":")
        if sep and key.strip() in DIRECTIVES:
            child = child or (key.strip() == "run" and value.strip() == "subprocess")
            continue
        if body:
            notes.append(body)
    return notes, child


def group_of(name: str) -> str:
    if name in CASES:
        return CASES[name][0]
    for prefix, group in PREFIX_GROUPS:
        if name.startswith(prefix):
            return group
    return "structure"


def console(command: str, code: int, output: str, where: str) -> str:
    body = f"$ {command}\n{output.rstrip()}\n$ echo $?\n{code}"
    return f"<!-- dir={where} -->\n```console\n{body}\n```"


def fence(lang: str, attr: str, text: str) -> str:
    """A fenced block; `attr` (case=NAME) goes in an HTML comment above it, where the test finds it
    and Markdown ignores it (an attribute after the language would stop it being a fence)."""
    return f"<!-- {attr} -->\n```{lang}\n{text.rstrip(chr(10))}\n```"


def case_section(path: Path) -> str:
    name = path.stem
    notes, child = case_header(path)
    text = path.read_bytes().decode("utf-8", "replace")
    parts = [f"### `{path.name}`", ""]
    if notes:
        parts += [" ".join(notes), ""]
    parts += [fence("yaml", f"case={path.name}", text), ""]
    for sub in sorted(set(re.findall(r"diagram:\s*(sub/[\w./-]+\.yaml)", text))):
        if (BAD / sub).is_file():
            parts += [f"with `{sub}`:", "", fence("yaml", f"case={sub}", (BAD / sub).read_text()), ""]
    command = f"blockrun validate {path.name}"
    code, output = run_blockrun(command, BAD, subprocess_only=child)
    parts += [console(command, code, output, "catalogue"), ""]
    fix = CASES.get(name, ("", ""))[1]
    if not fix:
        hint = re.search(r"^  hint: (.*)$", output, re.M)
        fix = hint.group(1) if hint else "See the message."
    parts += [f"**Fix:** {fix}", ""]
    return "\n".join(parts)


def example_section(ex: Example, folder: Path) -> str:
    parts = [f"### {ex.title}", ""]
    if ex.text:
        parts += [ex.text, ""]
    for fname, content in ex.files.items():
        lang = "yaml" if fname.endswith(".yaml") else "text"
        parts += [f"`{fname}`:", "", fence(lang, f"file={fname}", content), ""]
    for command in ex.commands:
        code, output = run_blockrun(command, folder)
        parts += [console(command, code, output, "examples"), ""]
    parts += [f"**Fix:** {ex.fix}", ""]
    return "\n".join(parts)


INTRO = """\
# Errors and how to fix them

<!-- Generated by tools/make_error_catalogue.py; do not edit by hand. Rerun the script after
     changing a message, a case in tests/diagrams/bad/ or an example in the script.
     tests/engine/test_error_catalogue_doc.py fails when this file is out of date. -->

Every error blockrun reports says where it is. A mistake in a diagram or on the command line
is printed as

    FILE:LINE:COL: error: [BLOCK.PORT: ]MESSAGE
      hint: WHAT TO TRY

and `blockrun` exits with status **2** (the hint line is there when the engine has a
suggestion; errors about the whole file, such as invalid UTF-8, have no line and column;
errors in the arguments say `<command line>`). Nothing runs before the whole diagram is
valid: `blockrun validate DIAGRAM.yaml` checks a diagram without running it. A numeric fault
while stepping is printed as

    runtime error: BLOCK.PORT: MESSAGE (t = TIME s, step K)

and exits with status **1**, after writing the samples recorded so far (`signals.csv`, and
`run.json` with `"status": "failed"`). A run stopped by Ctrl-C (SIGINT) or SIGTERM prints
`interrupted by SIGINT` (or `SIGTERM`) and exits with status **130**, also after writing what
it recorded, with `"status": "interrupted"` in `run.json`. A failure to write the output (a
full disk, a read-only file system) is printed as

    output error: cannot write PATH: REASON
      hint: WHAT TO TRY

and exits with status **1**; the earlier results in the output folder are left as they were
and no partial file is kept ([Outputs](format.md)).

A warning does not stop anything: `warning: not using the cache folder PATH: REASON; ...`
means that `--backend numba` found no private folder for its disk cache and compiles in
memory (the reasons and the fix are in
[Execution semantics](semantics.md#the-numba-backends-disk-cache)).

A warning is something that works but may not mean what you meant, or what other tools read:
a plain `yes`, `no`, `on` or `off` (any of YAML 1.1's spellings), which blockrun reads
as text and YAML 1.1 readers as a boolean ([format.md](format.md#plain-values-yaml-12-and-yaml-11)),
and a wire that brings a signal in one unit into an input that expects another (a `Clock`,
in s, into a `Barometer`'s position, in m: [format.md](format.md#recorded-signals-and-units)).
`blockrun validate` and `blockrun run` print it, unless `--quiet`, as

    FILE:LINE:COL: warning: MESSAGE
      hint: WHAT TO TRY

and the exit status is unchanged; from Python, `load(...).warnings` (the file's) and
`compile(...).warnings` (the wires') list them.

In the embedding API the same errors are exceptions: `blockrun.engine.DiagramError` (with
`.loc.file`, `.loc.line`, `.loc.col`, `.path`, `.hint`) from `load` and `compile`, and
`blockrun.engine.SimulationFault` (with `.block`, `.port`, `.t`, `.step`) from stepping.

The examples below are the files of the bad-diagram catalogue, `tests/diagrams/bad/`
(shown whole, with the comment lines that the catalogue's test reads, so that the line
numbers match), and a few command-line and runtime examples. Each message is exactly what
blockrun printed for it, but for two abbreviations: `<dir>` stands for the absolute path of
the folder the command ran in, and the usage lines that the argument parser prints before its
error (they list every option) are shortened to `usage: blockrun CMD ...`.
"""

FUZZING = """\
## Fuzzing the loader and the compiler

`tests/engine/test_fuzz.py` checks these guarantees on random mutants of the shipped
diagrams (deleted keys, values of the wrong type, renamed ports, swapped references, changed
block types, inserted unicode, truncated files, duplicated lines, changed indentation): each
mutant must end normally, in a located `DiagramError` or in a `SimulationFault`, never in
another exception and never in a hang. In CI each fuzz test runs the same 75 examples every
time. For a longer, random session set a budget:

    BLOCKRUN_FUZZ_EXAMPLES=3000 python -m pytest tests/engine/test_fuzz.py -q
    BLOCKRUN_FUZZ_EXAMPLES=3000 BLOCKRUN_FUZZ_SEED=12345 python -m pytest tests/engine/test_fuzz.py -q

(the second form repeats a random session exactly). A failure prints the mutant's text and a
`@reproduce_failure(...)` line; reduce it to a small diagram and add it to
`tests/diagrams/fuzz_found/` with an `# expect:` header, like the catalogue's cases.
"""


EXAMPLES += FMU_EXAMPLES


def build() -> str:
    order = {name: i for i, name in enumerate(CASES)}  # the table's order, new cases last
    cases = sorted(BAD.glob("*.yaml"), key=lambda p: (order.get(p.stem, len(order)), p.stem))
    by_group: dict[str, list[str]] = {key: [] for key, _, _ in GROUPS}
    for path in cases:
        by_group[group_of(path.stem)].append(case_section(path))
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for ex in EXAMPLES:
            for fname, content in ex.files.items():
                (folder / fname).parent.mkdir(parents=True, exist_ok=True)
                (folder / fname).write_text(content)
        for ex in EXAMPLES:
            by_group[ex.group].append(example_section(ex, folder))
    toc = ["## Contents", ""]
    for key, title, _ in GROUPS:
        anchor = re.sub(r"[^a-z0-9 -]", "", title.lower()).replace(" ", "-")
        toc.append(f"- [{title}](#{anchor}) ({len(by_group[key])})")
    toc.append("- [Fuzzing the loader and the compiler](#fuzzing-the-loader-and-the-compiler)")
    body = [INTRO, "\n".join(toc), ""]
    for key, title, text in GROUPS:
        body += [f"## {title}", "", text, ""] + by_group[key]
    body.append(FUZZING)
    return "\n".join(body).rstrip("\n") + "\n"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--check", action="store_true", help="do not write; exit 1 if docs/errors.md differs")
    ap.add_argument("--out", type=Path, default=DOC, help="where to write (default docs/errors.md)")
    args = ap.parse_args()
    text = build()
    if args.check:
        current = args.out.read_text(encoding="utf-8") if args.out.exists() else ""
        if current != text:
            print(f"{args.out} is out of date: run python tools/make_error_catalogue.py", file=sys.stderr)
            return 1
        print(f"{args.out} is up to date")
        return 0
    args.out.write_text(text, encoding="utf-8")
    print(f"wrote {args.out} ({len(sorted(BAD.glob('*.yaml')))} catalogue cases, {len(EXAMPLES)} examples)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
