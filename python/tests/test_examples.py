"""The examples run (mypy checks them in scripts/test-python.sh)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest


def run(script: Path, *args: str) -> str:
    env = dict(os.environ, MPLBACKEND="Agg")
    res = subprocess.run([sys.executable, str(script), *args], capture_output=True,
                         text=True, env=env, timeout=600)
    assert res.returncode == 0, res.stderr
    return res.stdout


def test_own_plant(examples_dir: Path) -> None:
    out = run(examples_dir / "own_plant.py", "--t-end", "3")
    assert "numpy plant" in out and "bsmc.Plant" in out


def test_reproduce_figures(examples_dir: Path, tmp_path: Path) -> None:
    pytest.importorskip("matplotlib")
    run(examples_dir / "reproduce_figures.py", "--t-end", "3", "--out", str(tmp_path))
    pngs = sorted(p.name for p in tmp_path.glob("*.png"))
    assert pngs == ["friction.png", "tracking_error.png"], pngs


def test_flexible_joint(examples_dir: Path, tmp_path: Path) -> None:
    pytest.importorskip("matplotlib")
    out = run(examples_dir / "flexible_joint.py", "--t-end", "2.5", "--out", str(tmp_path))
    assert "exact: RMS error" in out and "command-filtered: RMS error" in out
    assert (tmp_path / "flexible_joint.png").is_file()


def test_foxglove_layout(examples_dir: Path, tmp_path: Path) -> None:
    pytest.importorskip("matplotlib")
    pytest.importorskip("mcap_protobuf")
    layout = Path(os.environ.get("BSMC_SOURCES", examples_dir.parent)).parent / "docs" / \
        "foxglove" / "bsmc-layout.json"
    out = run(examples_dir / "foxglove_layout.py", "--t-end", "2", "--layout", str(layout),
              "--out", str(tmp_path / "layout.svg"))
    assert "8 panels, 24 series" in out
    assert (tmp_path / "layout.svg").stat().st_size > 10_000


def test_own_joint(examples_dir: Path, tmp_path: Path) -> None:
    out = run(examples_dir / "own_joint.py", "--seconds", "6", "--out", str(tmp_path))
    assert "continue bit-identically: True" in out, out
    assert (tmp_path / "identified.toml").is_file()


def test_the_examples_extra_has_every_package_the_examples_import(examples_dir: Path) -> None:
    """`pip install "./python[examples]"` is enough for every example: each
    top-level import of a package other than bsmc, numpy and the standard
    library (also `importlib.import_module("...")`) is in the extra."""
    import ast
    import re

    tomllib = pytest.importorskip("tomllib")
    pyproject = Path(os.environ.get("BSMC_SOURCES", examples_dir.parent)) / "pyproject.toml"
    extra = tomllib.loads(pyproject.read_text())["project"]["optional-dependencies"]["examples"]
    declared = {re.split(r"[<>=\[ ]", d)[0].replace("-", "_") for d in extra}
    # a distribution's import name where it differs from its name
    declared |= {"mcap_protobuf"} if "mcap_protobuf_support" in declared else set()
    stdlib = set(sys.stdlib_module_names)
    for script in sorted(examples_dir.glob("*.py")):
        tree = ast.parse(script.read_text())
        names = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names |= {a.name.split(".")[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names.add(node.module.split(".")[0])
            elif (isinstance(node, ast.Call) and getattr(node.func, "attr", "") == "import_module"
                  and node.args and isinstance(node.args[0], ast.Constant)):
                names.add(str(node.args[0].value).split(".")[0])
        third_party = names - stdlib - {"bsmc", "numpy", "__future__"}
        missing = third_party - declared
        assert not missing, f"{script.name} imports {sorted(missing)}, not in the examples extra"
