"""The suite's collection rule for its serial part (the README's test command runs ``-m serial``
after the parallel part): only the test files that mark tests serial are collected. Collecting the
rest -- every module's doctests import the whole package -- took each of its two workers about
10 s, then deselected all of it."""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent
SERIAL_MARK = "mark.serial"  # how a test file marks its tests serial (pytestmark or a decorator)


def pytest_ignore_collect(collection_path: Path, config: pytest.Config) -> bool | None:
    if config.getoption("markexpr", "") != "serial":
        return None
    if collection_path.is_dir():
        return None if collection_path == ROOT / "tests" or ROOT / "tests" in collection_path.parents else True
    if collection_path.suffix != ".py" or collection_path.name in ("conftest.py", "__init__.py"):
        return None
    try:
        return None if SERIAL_MARK in collection_path.read_text(encoding="utf-8") else True
    except OSError:
        return None
