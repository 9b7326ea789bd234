"""The bank file round trip and its damage cases; finding images by pattern; robots.toml."""

from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path

import numpy as np
import pytest

from tropha_cli.bank.features import DetectorConfig, Features
from tropha_cli.bank.model import Bank, BankEntry, RobotInfo
from tropha_cli.bank.source import find_images, load_robots_file, pattern_regex
from tropha_cli.bank.store import load_bank, save_bank
from tropha_cli.errors import DataError, InputError


def _bank() -> Bank:
    rng = np.random.default_rng(0)
    entries = [
        BankEntry(
            r,
            v,
            Features(rng.random((n, 2), dtype=np.float32), rng.random((n, 128), dtype=np.float32)),
            f"{r}/{v}",
        )
        for (r, v, n) in [(0, 0, 5), (0, 1, 7), (1, 1, 9)]
    ]
    robots = [RobotInfo("A", "first", 90.0, {"coil_height_mm": 80}), RobotInfo("B")]
    return Bank(
        DetectorConfig(), robots, [0.0, 180.0], entries, (64, 48), "2026-01-01T00:00:00+00:00"
    )


def test_round_trip_keeps_everything(tmp_path: Path) -> None:
    bank = _bank()
    save_bank(bank, tmp_path / "b.bank")
    back = load_bank(tmp_path / "b.bank")
    assert back.robots == bank.robots
    assert back.angles_deg == bank.angles_deg and back.image_size == (64, 48)
    assert back.detector == bank.detector
    for a, b in zip(back.entries, bank.entries, strict=True):
        assert (a.robot, a.view, a.source) == (b.robot, b.view, b.source)
        np.testing.assert_array_equal(a.features.descriptors, b.features.descriptors)
        np.testing.assert_array_equal(a.features.points_px, b.features.points_px)
    assert back.feature_counts().tolist() == [[5, 7], [-1, 9]]
    assert not list(tmp_path.glob("*.tmp")), "no temporary file left behind"
    (tmp_path / "plain").write_bytes(b"")  # the mode open() gives a new file here
    assert (tmp_path / "b.bank").stat().st_mode == (tmp_path / "plain").stat().st_mode


def test_truncated_foreign_and_newer_files_are_clear_errors(tmp_path: Path) -> None:
    path = tmp_path / "b.bank"
    save_bank(_bank(), path)
    data = path.read_bytes()
    (tmp_path / "cut.bank").write_bytes(data[: len(data) // 2])
    with pytest.raises(DataError, match="cut.bank is not a readable tropha bank"):
        load_bank(tmp_path / "cut.bank")
    np.savez(tmp_path / "other.npz", x=np.zeros(3))
    with pytest.raises(DataError, match="not a tropha bank"):
        load_bank(tmp_path / "other.npz")
    (tmp_path / "text.bank").write_text("hello")
    with pytest.raises(DataError, match="text.bank is not a tropha bank: it is a text file") as err:
        load_bank(tmp_path / "text.bank")
    assert "text.bank" not in (err.value.hint or ""), "no advice to build over another file"
    with np.load(path) as archive:
        arrays = {k: archive[k] for k in archive.files}
    meta = json.loads(arrays["meta"].tobytes())
    meta["version"] = 99
    arrays["meta"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    np.savez(tmp_path / "new.npz", **arrays)
    with pytest.raises(DataError, match="version 99") as err:
        load_bank(tmp_path / "new.npz")
    assert "tropha bank build" in (err.value.hint or "")
    with pytest.raises(DataError, match="does not exist"):
        load_bank(tmp_path / "missing.bank")


def _zip_with_meta(path: Path, meta_member: bytes) -> Path:
    """A bank file whose ``meta.npy`` member is replaced by ``meta_member``."""
    good = path.parent / "good.bank"
    save_bank(_bank(), good)
    with zipfile.ZipFile(good) as src, zipfile.ZipFile(path, "w") as dst:
        for name in src.namelist():
            dst.writestr(name, meta_member if name == "meta.npy" else src.read(name))
    return path


def _npy(array: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.save(buf, array)
    return buf.getvalue()


def _json_npy(meta: object) -> bytes:
    return _npy(np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8))


@pytest.mark.parametrize(
    ("member", "message"),
    [
        (b"not an npy record", "'meta' is not an array record"),
        (b"\x93NUMPY\x01\x00\x10\x00{'descr': '<u1',   \n", "not a readable tropha bank"),
        (_npy(np.frombuffer(b"{not json", dtype=np.uint8)), "'meta' is not JSON"),
        (_npy(np.frombuffer(b"\xff\xfe", dtype=np.uint8)), "'meta' is not JSON"),
        (_npy(np.zeros((2, 3))), "'meta' is a float64 array"),
        (_json_npy([1, 2]), "'meta' holds a list"),
        (_json_npy({"format": "tropha-bank", "version": 1, "detector": [1]}), "damaged"),
    ],
)
def test_a_zip_with_an_invalid_meta_record_is_an_error_naming_the_file(
    tmp_path: Path, member: bytes, message: str
) -> None:
    path = _zip_with_meta(tmp_path / "odd.bank", member)
    with pytest.raises(DataError, match=message) as err:
        load_bank(path)
    assert str(path) in str(err.value)
    assert "tropha bank build" in (err.value.hint or "")


def test_records_that_disagree_with_each_other_are_a_damaged_bank(tmp_path: Path) -> None:
    good = tmp_path / "b.bank"
    save_bank(_bank(), good)
    with np.load(good) as archive:
        meta = json.loads(archive["meta"].tobytes())
    for change, field in [
        ({"entries": [{**e, "view": 9} for e in meta["entries"]]}, "entries"),  # no such view
        ({"entries": [1, 2]}, "entries"),
        ({"entries": [{**e, "count": "x"} for e in meta["entries"]]}, "entries"),
        ({"robots": ["A", "B"]}, "robots"),
        ({"angles_deg": ["x", 90]}, "angles_deg"),
        ({"image_size": [640]}, "image_size"),
        ({"detector": [1]}, "detector"),
    ]:
        path = _zip_with_meta(tmp_path / "bad.bank", _json_npy({**meta, **change}))
        with pytest.raises(DataError, match="bad.bank is a damaged tropha bank") as err:
            load_bank(path)
        assert f"meta field '{field}'" in str(err.value), err.value  # names the field
    without = {key: value for key, value in meta.items() if key != "angles_deg"}
    path = _zip_with_meta(tmp_path / "bad.bank", _json_npy(without))
    with pytest.raises(DataError, match="meta field 'angles_deg' is missing"):
        load_bank(path)
    for change in [{"angles_deg": []}, {"angles_deg": [0, 10]}]:  # none, or not evenly spaced
        path = _zip_with_meta(tmp_path / "bad.bank", _json_npy({**meta, **change}))
        with pytest.raises(DataError, match="bad.bank is a damaged tropha bank"):
            load_bank(path)


def test_a_failed_write_keeps_the_old_bank_and_leaves_nothing(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / "b.bank"
    save_bank(_bank(), path)
    good = path.read_bytes()

    def savez_then_fail(handle, **arrays) -> None:
        handle.write(b"PK half an archive")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(np, "savez", savez_then_fail)
    with pytest.raises(DataError, match="cannot write bank file .*b.bank: No space left") as err:
        save_bank(_bank(), path)
    assert "-o" in (err.value.hint or "")
    assert path.read_bytes() == good
    assert [p.name for p in tmp_path.iterdir()] == ["b.bank"], "no temporary file left behind"


def test_pattern_fields_and_matching(tmp_path: Path) -> None:
    rx = pattern_regex("obj{robot}__{angle}.png")
    m = rx.match("obj12__135.png")
    assert m and m.group("robot") == "12" and m.group("angle") == "135"
    assert rx.match("obj12__135.png.bak") is None
    with pytest.raises(InputError, match="must contain"):
        pattern_regex("{robot}.png")
    for name in ["R1/0.png", "R1/45.png", "R2/0.png", "R2/notes.txt"]:
        (tmp_path / name).parent.mkdir(exist_ok=True)
        (tmp_path / name).write_bytes(b"x")
    images = find_images(tmp_path, "{robot}/{angle}.png")
    assert [(im.robot, im.angle_deg) for im in images] == [("R1", 0.0), ("R1", 45.0), ("R2", 0.0)]
    assert [im.robot for im in find_images(tmp_path, "{robot}/{angle}.png", [45.0])] == ["R1"]


def test_source_mistakes(tmp_path: Path) -> None:
    with pytest.raises(DataError, match="not a folder"):
        find_images(tmp_path / "nope", "{robot}/{angle}.png")
    (tmp_path / "R1").mkdir()
    (tmp_path / "R1" / "a.jpg").write_bytes(b"x")
    with pytest.raises(DataError, match="no image under .* matches"):
        find_images(tmp_path, "{robot}/{angle}.png")
    (tmp_path / "R1" / "0.png").write_bytes(b"x")
    (tmp_path / "R1" / "360.png").write_bytes(b"x")
    with pytest.raises(DataError, match="two images for robot 'R1' at 0 degrees"):
        find_images(tmp_path, "{robot}/{angle}.png")
    (tmp_path / "R1" / "360.png").unlink()
    with pytest.raises(DataError, match="none is at the requested angles"):
        find_images(tmp_path, "{robot}/{angle}.png", [90.0])


def test_robots_file(tmp_path: Path) -> None:
    assert load_robots_file(tmp_path, ["A"]) == [RobotInfo("A")]
    (tmp_path / "robots.toml").write_text(
        '[robot.A]\nlabel = "vacuum"\ncoil_view_deg = 450\nmass_kg = 3\n'
    )
    (a,) = load_robots_file(tmp_path, ["A"])
    assert (a.label, a.coil_view_deg, a.extra) == ("vacuum", 90.0, {"mass_kg": 3})
    (tmp_path / "robots.toml").write_text("[robot.A\n")
    with pytest.raises(DataError, match="robots.toml is not valid TOML"):
        load_robots_file(tmp_path, ["A"])
    (tmp_path / "robots.toml").write_bytes(b'[robot.A]\nlabel = "\xff"\n')
    with pytest.raises(DataError, match="robots.toml is not UTF-8 text"):
        load_robots_file(tmp_path, ["A"])
    for value in ['"front"', "true"]:
        (tmp_path / "robots.toml").write_text(f"[robot.A]\ncoil_view_deg = {value}\n")
        with pytest.raises(DataError, match="coil_view_deg must be a number"):
            load_robots_file(tmp_path, ["A"])
    (tmp_path / "robots.toml").write_text("[robot]\nA = 5\n")
    with pytest.raises(DataError, match="robot.A must be a table"):
        load_robots_file(tmp_path, ["A"])


def test_the_shipped_example_robots_file_parses(tmp_path: Path) -> None:
    example = Path(__file__).resolve().parents[2] / "bank" / "robots.example.toml"
    (tmp_path / "robots.toml").write_text(example.read_text())
    r1, r2 = load_robots_file(tmp_path, ["R1", "R2"])
    assert (r1.coil_view_deg, r2.coil_view_deg) == (90.0, 270.0)
