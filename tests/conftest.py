"""Shared fixtures: the real data set, and the demo bank (rendered once per session).

The guard that fails a test which leaves a port or bus open is ``rig_leak_guard.py``, imported by
the hardware, rig and simulator tests that open them.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

PROJECT_ROOT = Path(__file__).resolve().parents[1]


def shared_data_dir() -> Path:
    """The real test data: ``TROPHA_TEST_DATA`` or ``../shared/data`` from the project root."""
    env = os.environ.get("TROPHA_TEST_DATA")
    return Path(env) if env else PROJECT_ROOT.parent / "shared" / "data"


@pytest.fixture(scope="session")
def real_data() -> Path:
    """The real data folder; fails under CI (where it must exist), skips elsewhere."""
    path = shared_data_dir()
    if not path.is_dir():
        message = f"real test data not found at {path} (set TROPHA_TEST_DATA)"
        if os.environ.get("CI", "").lower() in ("1", "true", "yes"):
            pytest.fail(message)
        pytest.skip(message)
    return path


COIL_PATTERN = "obj{robot}__{angle}.png"


@pytest.fixture(scope="session")
def coil(real_data: Path) -> Path:
    """COIL-100's images (obj{robot}__{angle}.png, every 5 degrees)."""
    return real_data / "coil-100"


@pytest.fixture(scope="session")
def coil_bank(coil: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A bank of every COIL object at 8 viewpoints (0, 45, ... 315), by ``tropha bank build``;
    its other views are unseen queries."""
    from click.testing import CliRunner

    from tropha_cli.cli import tropha

    out = tmp_path_factory.mktemp("coil") / "coil.bank"
    result = CliRunner().invoke(
        tropha,
        ["bank", "build", str(coil), "--pattern", COIL_PATTERN, "--angles", "0:360:45", "-o", str(out)],
        catch_exceptions=False,
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    return out


@pytest.fixture(scope="session")
def demo_bank_src(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The demo's rendered bank sources: robots R1..R4 x 8 viewpoints under {robot}/{angle}.png."""
    from tropha_cli.sim.world.demo import demo_robots, write_bank_sources

    return write_bank_sources(tmp_path_factory.mktemp("demo") / "bank-src", demo_robots())


@pytest.fixture(scope="session")
def demo_bank_file(demo_bank_src: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The demo bank built from ``demo_bank_src`` by ``tropha bank build``."""
    from click.testing import CliRunner

    from tropha_cli.cli import tropha

    out = tmp_path_factory.mktemp("bank") / "demo.bank"
    result = CliRunner().invoke(
        tropha, ["bank", "build", str(demo_bank_src), "-o", str(out)], catch_exceptions=False
    )
    assert result.exit_code == 0, result.output
    return out


@pytest.fixture(scope="session")
def sim_world(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A simulated docking world prepared by ``tropha sim prepare`` (once per session).

    TROPHA_TEST_WORLD names a world prepared beforehand to use instead (``make mutation`` runs
    a session per mutant: preparing one each time would take most of the run).
    """
    from tropha_cli.cli import tropha

    given = os.environ.get("TROPHA_TEST_WORLD")
    if given:
        return Path(given)
    out = tmp_path_factory.mktemp("sim") / "world"
    tropha.main(args=["sim", "prepare", str(out)], prog_name="tropha", standalone_mode=False)
    return out


@pytest.fixture(scope="session")
def live_profile(sim_world: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """rigs/transmitter-sim.toml pointed at the session's prepared world, its DBC beside it,
    the base simulator at 10x real time (the profile's 4x is what bench_live's figures use):
    the same docking, each fault and its handling the same, in half the time."""
    import shutil

    folder = tmp_path_factory.mktemp("live")
    shutil.copy(PROJECT_ROOT / "rigs" / "tropha_charger.dbc", folder)
    text = (PROJECT_ROOT / "rigs" / "transmitter-sim.toml").read_text()
    text = text.replace("../out/demo/world", str(sim_world))
    text = text.replace("time_scale = 4.0", "time_scale = 10.0")
    path = folder / "transmitter-sim.toml"
    path.write_text(text)
    return path
