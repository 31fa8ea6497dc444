"""The plugin author's reference is generated from the value types' own fields and stays in step with them."""

from pathlib import Path

from mission.tools.api_docs import class_fields, reference, value_classes

DOCS = Path(__file__).resolve().parent.parent / "docs" / "plugin-api.md"


def test_every_field_of_every_value_type_says_what_it_is():
    undocumented = [f"{node.name}.{field.name}" for node in value_classes() for field in class_fields(node) if not field.doc]
    assert undocumented == [], "add a docstring under each field in mission/types.py"


def test_the_committed_reference_is_the_generated_one():
    assert DOCS.read_text(encoding="utf-8") == reference(), "run: python -m mission.tools.api_docs > docs/plugin-api.md"


def test_the_reference_names_the_fields_plugin_authors_guessed():
    text = reference()
    assert "| `battery_fraction` | `float` | required | Charge left, 0 to 1" in text
    for name in ("Telemetry", "Frame", "RopeDetection", "Defect", "DefectKindSpec"):
        assert f"## `{name}`" in text
