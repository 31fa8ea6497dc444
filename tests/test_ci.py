"""CI runs exactly the test command the README gives a newcomer."""

from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def readme_test_command() -> str:
    """The shell line in the code block after the README's ``<!-- test-command -->`` marker."""
    after = (ROOT / "README.md").read_text().split("<!-- test-command -->", 1)[1]
    block = after.split("```", 2)[1]
    return block.removeprefix("sh").strip()


def test_ci_runs_the_readme_test_command_verbatim():
    command = readme_test_command()
    assert "pytest" in command
    ci_lines = [line.strip() for line in (ROOT / ".ci" / "run").read_text().splitlines()]
    assert command in ci_lines
