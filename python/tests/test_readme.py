"""The Python snippets of the READMEs run as pasted: the "## Python" section
of the repository's README.md and the "## API" section of python/README.md,
with no deprecated name in them."""

from __future__ import annotations

import re
from pathlib import Path
from typing import List

import pytest


def python_blocks(path: Path, heading: str) -> List[str]:
    text = path.read_text(encoding="utf-8")
    start = text.index(f"\n{heading}\n")
    end = text.find("\n## ", start + 1)
    return re.findall(r"```python\n(.*?)```", text[start:end if end >= 0 else None], re.S)


@pytest.mark.filterwarnings("error::DeprecationWarning")
@pytest.mark.parametrize("readme,heading", [
    ("README.md", "## Python"),
    ("python/README.md", "## API"),
])
def test_readme_snippets_run(examples_dir: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                             readme: str, heading: str) -> None:
    path = examples_dir.parent.parent / readme
    blocks = python_blocks(path, heading)
    assert blocks, f"no python block under {heading} in {readme}"
    monkeypatch.chdir(tmp_path)  # run.to_mcap("run.mcap") writes here
    for block in blocks:
        exec(compile(block, str(path), "exec"), {"__name__": "readme"})
