"""The lock in requirements/ is what setup.cfg asks for: every dependency pinned within its range."""

from __future__ import annotations

import configparser
import re
from pathlib import Path

from packaging.requirements import Requirement
from packaging.utils import canonicalize_name
from packaging.version import Version

ROOT = Path(__file__).resolve().parents[1]
PIN = re.compile(r"^([A-Za-z0-9_.\-\[\]]+)==([^\s;]+)\s*(?:;\s*(.+))?$")


def _requirements(section: str, key: str) -> list[Requirement]:
    cfg = configparser.ConfigParser()
    cfg.read(ROOT / "setup.cfg")
    lines = [line.split("#")[0].strip() for line in cfg[section][key].splitlines()]
    return [Requirement(line) for line in lines if line]


def _pins(path: Path) -> dict[str, list[tuple[Version, str]]]:
    """Package -> [(version, marker)] of a lock made by ``uv pip compile --universal``."""
    pins: dict[str, list[tuple[Version, str]]] = {}
    for line in path.read_text().splitlines():
        match = PIN.match(line.strip())
        if match:
            name, version, marker = match.groups()
            pins.setdefault(canonicalize_name(name), []).append((Version(version), marker or ""))
    return pins


def _check(requirements: list[Requirement], lock: Path) -> list[str]:
    pins = _pins(lock)
    problems = []
    for req in requirements:
        found = pins.get(canonicalize_name(req.name))
        if not found:
            problems.append(f"{req} is not in {lock.name}")
            continue
        for version, marker in found:
            if version not in req.specifier:
                problems.append(f"{lock.name} pins {req.name}=={version} ({marker}), outside {req}")
    return problems


def test_the_lock_pins_every_dependency_within_setup_cfgs_range() -> None:
    runtime = _requirements("options", "install_requires")
    assert len(runtime) >= 10  # the parse found them
    assert _check(runtime, ROOT / "requirements" / "lock.txt") == []


def test_the_test_lock_pins_the_test_extras_and_the_same_runtime_versions() -> None:
    runtime = _requirements("options", "install_requires")
    test = _requirements("options.extras_require", "test")
    assert _check(runtime + test, ROOT / "requirements" / "test.txt") == []
    lock, test_lock = (
        _pins(ROOT / "requirements" / "lock.txt"),
        _pins(ROOT / "requirements" / "test.txt"),
    )
    differ = {
        name: (pins, test_lock.get(name))
        for name, pins in lock.items()
        if test_lock.get(name) != pins
    }
    assert differ == {}


def test_a_version_outside_the_range_is_caught(tmp_path: Path) -> None:
    lock = tmp_path / "lock.txt"
    lock.write_text(
        "numpy==1.20.0\n    # via tropha\nclick==8.1.7 ; python_full_version >= '3.11'\n"
    )
    problems = _check(
        [Requirement("numpy>=1.24"), Requirement("click>=8.1"), Requirement("mcap>=1.6")], lock
    )
    assert problems == [
        "lock.txt pins numpy==1.20.0 (), outside numpy>=1.24",
        "mcap>=1.6 is not in lock.txt",
    ]
