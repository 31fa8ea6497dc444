"""The plugin author's reference of the values that cross layers, generated from ``mission.types`` itself: each
class's docstring and each field's name, type, default and the docstring under it.

``python -m mission.tools.api_docs > docs/plugin-api.md`` writes it; ``tests/test_api_docs.py`` fails when the
file and the types disagree, or when a field has no docstring.
"""

from __future__ import annotations

import ast
import inspect
import sys
from dataclasses import dataclass

from mission import types

HEADER = """# Values a plugin receives and returns

Generated from `mission/types.py` by `python -m mission.tools.api_docs > docs/plugin-api.md`; a test keeps
the two in step. Units are in the names (`_m`, `_cm`, `_mm`, `_px`, `_s`, `_rad`); a fraction is 0 to 1
(`battery_fraction` 0.87 is 87 %). Plugins see these values only, never the simulator's truth.
"""


@dataclass(frozen=True)
class FieldDoc:
    """One field of a value type as the reference shows it."""

    name: str
    annotation: str
    default: str | None
    doc: str


def class_fields(node: ast.ClassDef) -> list[FieldDoc]:
    """The annotated fields of a class body, each with the string literal that follows it (empty if none)."""
    fields = []
    body = node.body
    for i, statement in enumerate(body):
        if not (isinstance(statement, ast.AnnAssign) and isinstance(statement.target, ast.Name)):
            continue
        following = body[i + 1] if i + 1 < len(body) else None
        doc = ""
        if isinstance(following, ast.Expr) and isinstance(following.value, ast.Constant) and isinstance(following.value.value, str):
            doc = " ".join(following.value.value.split())
        default = ast.unparse(statement.value) if statement.value is not None else None
        fields.append(FieldDoc(statement.target.id, ast.unparse(statement.annotation), default, doc))
    return fields


def value_classes() -> list[ast.ClassDef]:
    """The dataclasses of ``mission.types``, in the order the module defines them."""
    tree = ast.parse(inspect.getsource(types))
    return [node for node in tree.body if isinstance(node, ast.ClassDef)
            and any("dataclass" in ast.unparse(decorator) for decorator in node.decorator_list)]


def reference() -> str:
    """The whole reference as Markdown."""
    parts = [HEADER]
    for node in value_classes():
        parts.append(f"\n## `{node.name}`\n\n{inspect.cleandoc(ast.get_docstring(node) or '')}\n")
        parts.append("\n| field | type | default | meaning |\n|---|---|---|---|\n")
        for field in class_fields(node):
            default = "required" if field.default is None else f"`{field.default}`"
            annotation = field.annotation.replace("|", "\\|")  # a | inside a cell ends it
            parts.append(f"| `{field.name}` | `{annotation}` | {default} | {field.doc.replace('|', '/')} |\n")
    return "".join(parts)


if __name__ == "__main__":
    sys.stdout.write(reference())
