"""The Python examples of the README and of the getting-started page run, and the README's test command is the one CI runs."""

import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"
#: The pages whose ```python blocks are run; the getting-started page holds the Python API's examples.
EXAMPLE_PAGES = (README, README.parent / "docs" / "getting-started.md")


def test_python_examples_run():
    blocks = {page: re.findall(r"```python\n(.*?)```", page.read_text(), flags=re.S) for page in EXAMPLE_PAGES}
    assert blocks[EXAMPLE_PAGES[1]]  # the Python API's examples are there
    for page, page_blocks in blocks.items():
        for block in page_blocks:
            exec(compile(block, page.name, "exec"), {})


def test_ci_runs_the_readme_test_command():
    text = README.read_text()
    command = re.search(r"<!-- test-command -->\n```sh\n(.*?)\n```", text).group(1)
    assert "pytest" in command and "venv" in command
    ci = (README.parent / ".ci" / "run").read_text()
    assert "test-command" in ci
