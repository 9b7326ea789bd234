"""The strict TOML table reader: kinds, unknown and missing fields, and where a value came from."""

from __future__ import annotations

from pathlib import Path

import pytest

from tropha_cli.config import apply_settings, document, parse_setting, read_document
from tropha_cli.errors import DataError, InputError

TEXT = """
name = "bench"
[base]
port = "/dev/ttyUSB0"
speed_mm_s = 100
[base.wheels]
diameter_mm = 72.0
"""


def read(
    tmp_path: Path, settings: tuple[str, ...] = (), text: str = TEXT
) -> tuple[str, float, float]:
    """A small profile of another kind (as a transmitter profile would be), read strictly."""
    path = tmp_path / "p.toml"
    path.write_text(text)
    doc = apply_settings(read_document(path, "transmitter profile"), settings)
    top = doc.root()
    top.get("name", str)
    base = top.table("base")
    port, speed = base.get("port", str), base.positive("speed_mm_s")
    wheels = base.table("wheels")
    diameter = wheels.positive("diameter_mm")
    wheels.done()
    base.done()
    top.done()
    return port, speed, diameter


def test_reads_and_overrides_any_profile(tmp_path: Path) -> None:
    assert read(tmp_path) == ("/dev/ttyUSB0", 100.0, 72.0)
    assert read(tmp_path, ("base.port=/dev/ttyACM1", "base.wheels.diameter_mm=70")) == (
        "/dev/ttyACM1", 100.0, 70.0)  # fmt: skip


@pytest.mark.parametrize(
    ("setting", "message"),
    [
        ("base.speed_mm_s=fast", "--set base.speed_mm_s=fast: field 'base.speed_mm_s' must be a number, not 'fast'"),
        ("base.speed_mm_s=-3", "--set base.speed_mm_s=-3: field 'base.speed_mm_s' must be positive"),
        ("base.speed_mm_s=nan", "is not a finite number"),
        ("base.wheels.radius_mm=36", "--set base.wheels.radius_mm=36: unknown field 'base.wheels.radius_mm'"),
        ("base.wheels={ }", "--set base.wheels={ }: missing field 'base.wheels.diameter_mm'"),
        ("base.port.x=1", "--set base.port.x=1: 'base.port' is a value, not a table"),
        ("base.motor.amps=2", "--set base.motor.amps=2: unknown field 'base.motor'"),  # a table --set made
    ],
)  # fmt: skip
def test_a_bad_setting_is_an_input_error_naming_it(
    tmp_path: Path, setting: str, message: str
) -> None:
    with pytest.raises(InputError) as err:
        read(tmp_path, (setting,))
    assert message in err.value.message and "p.toml" not in err.value.message


def test_bad_file_values_name_the_file_and_field(tmp_path: Path) -> None:
    path = tmp_path / "p.toml"
    for old, new, message in [
        ("speed_mm_s = 100", 'speed_mm_s = "100"', "field 'base.speed_mm_s' must be a number"),
        (
            "speed_mm_s = 100",
            "speed_mm_s = true",
            "field 'base.speed_mm_s' must be a number, not True",
        ),
        ("diameter_mm = 72.0", "diameter = 72.0", "missing field 'base.wheels.diameter_mm'"),
        (
            "diameter_mm = 72.0",
            "diameter_mm = 72.0\nradius_mm = 36",
            "unknown field 'base.wheels.radius_mm'",
        ),
        ('port = "/dev/ttyUSB0"', "", "missing field 'base.port'"),
        ("[base.wheels]", "wheels = 3\n[x]", "[base.wheels] must be a table"),
    ]:
        with pytest.raises(DataError) as err:
            read(tmp_path, text=TEXT.replace(old, new))
        assert err.value.message.startswith(f"{path}: ") and message in err.value.message


def test_unknown_field_hint_lists_the_known_ones() -> None:
    top = document({"a": 1, "b": 2}, "x.toml").root()
    top.get("a", int)
    with pytest.raises(DataError) as err:
        top.done()
    assert err.value.hint == "known fields of [top level]: a"


def test_files_that_cannot_be_read(tmp_path: Path) -> None:
    with pytest.raises(DataError, match="profile .*none.toml does not exist"):
        read_document(tmp_path / "none.toml", "profile")
    (tmp_path / "bad.toml").write_text("[a\n")
    with pytest.raises(DataError, match="bad.toml is not valid TOML"):
        read_document(tmp_path / "bad.toml", "profile")
    (tmp_path / "latin.toml").write_bytes(b'a = "\xff"\n')
    with pytest.raises(DataError, match="is not UTF-8 text"):
        read_document(tmp_path / "latin.toml", "profile")
    # A file of another kind is named as what it is, not as bad TOML or bad UTF-8.
    (tmp_path / "camera.yaml").write_text("%YAML:1.0\n---\nimage_width: 640\n")
    with pytest.raises(DataError, match="camera.yaml is a YAML file .*, not a profile"):
        read_document(tmp_path / "camera.yaml", "profile")
    (tmp_path / "view.png").write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(64))
    with pytest.raises(DataError, match="view.png is a PNG image, not a dock reference"):
        read_document(tmp_path / "view.png", "dock reference")


def test_setting_syntax() -> None:
    assert parse_setting("a.b=50") == (("a", "b"), 50)
    assert parse_setting("a.b = [1, 2]") == (("a", "b"), [1, 2])
    assert parse_setting("a=/dev/ttyACM0") == (("a",), "/dev/ttyACM0")
    for bad in ("a.b", "=5", "a..b=1"):
        with pytest.raises(InputError, match="is not FIELD=VALUE"):
            parse_setting(bad)
