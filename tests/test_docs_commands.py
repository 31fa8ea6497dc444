"""docs/writing-plugins.md, run as written: its files are written and its shell blocks run in a fresh environment.

The page marks each fenced block with an HTML comment on the line before it: ``<!-- file: PATH -->``
(write the block to PATH), ``<!-- run -->`` or ``<!-- run exit=N -->`` (run it with bash and expect exit
code 0, or N), or ``<!-- no-run: why -->``. Every ``bash`` block must be marked, so none can rot unseen.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import pytest

from fresh_venv import REPO, make_fresh_venv

PAGE = REPO / "docs" / "writing-plugins.md"
MARKER = re.compile(r"<!-- (?P<kind>file|run|no-run)(?::\s*(?P<path>[^ ]+?))?(?: exit=(?P<exit>\d+))?(?::.*)? -->")
FENCE = re.compile(r"^```(?P<lang>\w*)\s*$")


@dataclass(frozen=True)
class Block:
    """One fenced block of the page, with its marker (None when unmarked)."""

    line: int
    lang: str
    body: str
    kind: str | None
    path: str | None = None
    exit_code: int = 0


def blocks(text: str) -> list[Block]:
    """Every fenced block of a Markdown page, in order, with the marker on the line before it."""
    lines = text.splitlines()
    found, index = [], 0
    while index < len(lines):
        fence = FENCE.match(lines[index])
        if fence is None:
            index += 1
            continue
        end = next(i for i in range(index + 1, len(lines)) if lines[i].startswith("```"))
        marker = MARKER.fullmatch(lines[index - 1].strip()) if index else None
        found.append(Block(
            line=index + 1, lang=fence["lang"], body="\n".join(lines[index + 1 : end]) + "\n",
            kind=marker["kind"] if marker else None, path=marker["path"] if marker else None,
            exit_code=int(marker["exit"]) if marker and marker["exit"] else 0,
        ))
        index = end + 1
    return found


def test_every_shell_block_is_marked_run_or_no_run() -> None:
    unmarked = [block.line for block in blocks(PAGE.read_text()) if block.lang == "bash" and block.kind not in ("run", "no-run")]
    assert not unmarked, f"{PAGE}: bash blocks without a run/no-run marker at lines {unmarked}"


def test_the_page_writes_files_and_runs_commands() -> None:
    kinds = [block.kind for block in blocks(PAGE.read_text())]
    assert kinds.count("file") >= 4 and kinds.count("run") >= 6


@pytest.mark.slow
def test_the_walk_through_runs_as_written(tmp_path: Path) -> None:
    venv = make_fresh_venv(tmp_path)
    work = tmp_path / "work"
    work.mkdir()
    for block in blocks(PAGE.read_text()):
        if block.kind == "file":
            assert block.path is not None and not Path(block.path).is_absolute() and ".." not in Path(block.path).parts
            (work / block.path).parent.mkdir(parents=True, exist_ok=True)
            (work / block.path).write_text(block.body)
        elif block.kind == "run":
            result = venv.run(block.body, cwd=work)
            assert result.returncode == block.exit_code, (
                f"{PAGE.name}:{block.line}: exit code {result.returncode}, expected {block.exit_code}\n"
                f"$ {block.body}{result.stdout}{result.stderr}"
            )
