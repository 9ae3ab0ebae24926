"""The README's Python example runs, and its test command is the one CI runs."""

import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def test_python_examples_run():
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)
    assert blocks
    for block in blocks:
        exec(compile(block, "README.md", "exec"), {})


def test_ci_runs_the_readme_test_command():
    text = README.read_text()
    command = re.search(r"<!-- test-command -->\n```sh\n(.*?)\n```", text).group(1)
    assert "pytest" in command and "venv" in command
    ci = (README.parent / ".ci" / "run").read_text()
    assert "test-command" in ci
