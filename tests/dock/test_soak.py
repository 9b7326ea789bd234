"""The soak in CI: 50 simulated trials with a real robot's errors and each fault kind in 10 % of
them (``dock/run/soak.py``; ``make bench`` runs 1000). Nothing is lost: every trial finishes
(no traceback), leaves a complete log that replays with the decisions compared, and every
failure carries its Nav2 code."""

from __future__ import annotations

from pathlib import Path

from tropha_cli.dock.run.soak import FAULT_KINDS, run_soak, soak_specs


def test_the_soaks_faults_come_in_their_share() -> None:
    specs = soak_specs(1000, 2026)
    from tropha_cli.dock.run.soak import fault_name

    kinds = [fault_name(s) for s in specs]
    for kind in FAULT_KINDS:
        assert 70 <= kinds.count(kind) <= 130, (kind, kinds.count(kind))  # 10 % of 1000, +-3 sigma
    assert soak_specs(50, 2026) == specs[:50]  # the same trials whatever the count


def test_fifty_trials_lose_nothing(sim_world: Path, tmp_path: Path) -> None:
    report = run_soak(sim_world, 50, 2026, tmp_path, jobs=2)
    assert report["finished"] == report["logs"] == 50
    assert report["logs_replay_and_agree"] == 50, report["disagree"]
    assert report["failures_without_a_nav2_code"] == []
    assert report["docked_without_fault"] >= 0.9, report["by_fault"]
