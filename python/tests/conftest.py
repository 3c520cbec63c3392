"""Shared fixtures. The tests import the *installed* bsmc (scripts/test-python.sh
installs the wheel into a fresh venv and runs pytest from outside the sources);
``test_installed.py`` checks that."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path
from typing import Any, Callable, List

import pytest


@pytest.fixture(scope="session")
def bsmc_cli() -> Callable[..., Any]:
    """Runs the `bsmc` CLI (path in $BSMC_BIN) and parses its JSON output."""
    exe = os.environ.get("BSMC_BIN")
    if not exe:
        pytest.skip("BSMC_BIN is not set (scripts/test-python.sh sets it)")
    if not Path(exe).is_file():
        pytest.fail(f"BSMC_BIN={exe} does not exist")

    def call(*args: str) -> Any:
        out = subprocess.run(
            [exe, *args, "--json"], check=True, capture_output=True, text=True
        ).stdout
        return json.loads(out)

    return call


@pytest.fixture(scope="session")
def examples_dir() -> Path:
    d = os.environ.get("BSMC_EXAMPLES")
    if not d:
        pytest.skip("BSMC_EXAMPLES is not set (scripts/test-python.sh sets it)")
    return Path(d)


def sets(overrides: dict) -> List[str]:
    """CLI `--set` arguments for an overrides dict."""
    out: List[str] = []
    for k, v in overrides.items():
        out += ["--set", f"{k}={v}"]
    return out
