"""The tests drive the installed wheel, and the wheel carries the package, the
stubs and the py.typed marker."""

from __future__ import annotations

import importlib.metadata
import os
import zipfile
from pathlib import Path

import pytest

import bsmc

REQUIRED = ("bsmc/__init__.py", "bsmc/_bsmc.pyi", "bsmc/py.typed")


def test_imported_from_site_packages_not_sources() -> None:
    here = Path(bsmc.__file__).resolve()
    assert "site-packages" in here.parts, here
    sources = os.environ.get("BSMC_SOURCES")
    if sources:
        src = Path(sources).resolve()
        assert src not in here.parents, f"bsmc imported from the sources: {here}"


def test_installed_files() -> None:
    files = {str(f).replace("\\", "/") for f in importlib.metadata.files("bsmc") or []}
    for name in REQUIRED:
        assert name in files, (name, sorted(files))
    assert any(f.startswith("bsmc/_bsmc") and f.endswith((".so", ".pyd")) for f in files)
    for name in REQUIRED:
        assert (Path(bsmc.__file__).parent / Path(name).name).is_file()


def test_wheel_file_list() -> None:
    wheel = os.environ.get("BSMC_WHEEL")
    if not wheel:
        pytest.skip("BSMC_WHEEL is not set (scripts/test-python.sh sets it)")
    names = set(zipfile.ZipFile(wheel).namelist())
    for name in REQUIRED:
        assert name in names, (name, sorted(names))
    assert any(n.startswith("bsmc/_bsmc") and n.endswith(".abi3.so") for n in names), names
    # abi3 for CPython >= 3.9: one wheel for every later version
    assert "-cp39-abi3-" in Path(wheel).name, wheel
    # only the package: no tests, examples or benches in the wheel
    assert not any(n.startswith(("tests/", "examples/", "benches/")) for n in names)


def test_all_is_explicit_and_resolves() -> None:
    assert isinstance(bsmc.__all__, list)
    for name in bsmc.__all__:
        assert hasattr(bsmc, name), name
    for name in ["Controller", "Plant", "simulate", "compare", "sweep", "scenarios",
                 "BsmcError", "ConfigError", "Run", "StepOutput"]:
        assert name in bsmc.__all__


def test_public_objects_have_docstrings() -> None:
    for name in bsmc.__all__:
        obj = getattr(bsmc, name)
        if callable(obj) and not name[0].isupper() or isinstance(obj, type):
            assert obj.__doc__ and obj.__doc__.strip(), name
    for cls in (bsmc.Controller, bsmc.Plant, bsmc.StepOutput):
        for attr, member in vars(cls).items():
            if not attr.startswith("_"):
                assert member.__doc__ and member.__doc__.strip(), f"{cls.__name__}.{attr}"


def test_version_matches_metadata() -> None:
    assert bsmc.__version__ == importlib.metadata.version("bsmc")
