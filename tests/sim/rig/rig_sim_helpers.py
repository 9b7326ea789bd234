"""Shared helpers for the rig simulator tests: the project's profile and DBC."""

from __future__ import annotations

from pathlib import Path

from tropha_cli.rig.profile import RigProfile, load_profile

ROOT = Path(__file__).resolve().parents[3]
SIM_PROFILE = ROOT / "rigs" / "sim.toml"


def sim_profile(**overrides: object) -> RigProfile:
    """rigs/sim.toml with command-line style overrides."""
    return load_profile(SIM_PROFILE).with_overrides(**overrides)
