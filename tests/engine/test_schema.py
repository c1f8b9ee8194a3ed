"""The JSON Schema: generated from the block models, shipped in docs/, valid for every diagram."""
from __future__ import annotations

import json
from pathlib import Path

import jsonschema
import pytest

from blockrun.engine.model import registry
from blockrun.engine.format.schema import diagram_schema
from blockrun.engine.format.yamlio import read_yaml_file

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = sorted((ROOT / "diagrams").rglob("*.yaml"))


def test_shipped_schema_file_is_up_to_date():
    shipped = json.loads((ROOT / "docs" / "diagram.schema.json").read_text())
    assert shipped == json.loads(json.dumps(diagram_schema())), \
        "regenerate it: blockrun schema > docs/diagram.schema.json"


def test_schema_is_valid_and_has_a_branch_per_block_type():
    schema = diagram_schema()
    jsonschema.Draft202012Validator.check_schema(schema)
    titles = {b["then"]["title"] for b in schema["$defs"]["block"]["allOf"]}
    assert titles == set(registry.all_types())


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_shipped_diagram_validates_against_the_schema(path):
    data = json.loads(json.dumps(read_yaml_file(path)))
    jsonschema.Draft202012Validator(diagram_schema()).validate(data)


def test_schema_rejects_an_unknown_parameter():
    data = {"blockrun": 1, "blocks": {"g": {"type": "Gain", "gian": 2, "inputs": ["g"]}}}
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.Draft202012Validator(diagram_schema()).validate(data)
