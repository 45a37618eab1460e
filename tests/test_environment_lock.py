"""requirements.lock pins every dependency of pyproject.toml (dev tools included), and
pyproject.toml's ranges are the tested ones: each admits its pin and stops before the next
minor release."""

import re
import tomllib
from pathlib import Path

from packaging.requirements import Requirement
from packaging.specifiers import SpecifierSet
from packaging.version import Version

ROOT = Path(__file__).resolve().parents[1]


def _name(requirement: str) -> str:
    return re.split(r"[\[<>=!~; ]", requirement, maxsplit=1)[0].lower().replace("_", "-")


def _requirements() -> list[str]:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    return project["dependencies"] + project["optional-dependencies"]["dev"]


def _pins() -> dict[str, str]:
    lines = [line.strip() for line in (ROOT / "requirements.lock").read_text().splitlines()
             if line.strip() and not line.startswith("#")]
    pins = {}
    for line in lines:
        name, _, version = line.partition("==")
        assert version and re.fullmatch(r"[\w.+!-]+", version), f"not a pin: {line}"
        assert _name(name) not in pins, f"pinned twice: {line}"
        pins[_name(name)] = version
    return pins


def test_the_lock_pins_every_dependency_exactly_once():
    wanted = {_name(r) for r in _requirements()}
    pins = _pins()
    assert wanted <= set(pins), f"not pinned: {sorted(wanted - set(pins))}"
    assert "ccdmpc" not in pins


def test_every_range_is_the_tested_one():
    """``>=`` the pinned version, ``<`` the next minor release of it."""
    pins = _pins()
    for text in _requirements():
        requirement = Requirement(text)
        pin = Version(pins[_name(requirement.name)])
        tested = SpecifierSet(f">={pin},<{pin.major}.{pin.minor + 1}")
        assert requirement.specifier == tested, f"{text}: expected {requirement.name}{tested}"
