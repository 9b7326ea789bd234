"""A fleet's replay regression on a Dask cluster: the same per-log answers as one process.

CI runs it on a LocalCluster of 2 workers (``--scheduler local:2``) over 20 logs of simulated
trials; ``tropha dock --sim --trials N --scheduler`` gives the same trials as one process.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from cli_runner import run_main

# What a report says of a log that does not depend on where or how fast it ran
TIMING = ("replay_s", "speed_x", "decisions_per_s")


def _answers(report: dict) -> list[dict]:
    return [{k: v for k, v in r.items() if k not in TIMING} for r in report["results"]]


@pytest.fixture(scope="module")
def fleet_logs(sim_world: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("fleet")
    args = ["dock", "--sim", str(sim_world), "--trials", "20", "--seed", "5", "--jobs", "2",
            "--log-dir", str(folder), "--json"]  # fmt: skip
    code = _run(args)
    assert code in (0, 5)  # a failed trial still leaves its log, which must replay as it ran
    assert len(list(folder.glob("*.mcap"))) == 20
    return folder


def _run(args: list[str]) -> int:
    from tropha_cli.cli import main

    try:
        main(args)
    except SystemExit as done:
        return int(done.code or 0)
    return 0


def test_twenty_logs_on_a_local_cluster_answer_as_on_one_process(fleet_logs: Path, capsys) -> None:
    code, out, err = run_main(
        ["dock", "--replay", str(fleet_logs), "--jobs", "1", "--json"], capsys
    )
    assert code == 0, err
    alone = json.loads(out)
    code, out, err = run_main(
        ["dock", "--replay", str(fleet_logs), "--scheduler", "local:2", "--json"], capsys
    )
    assert code == 0, err
    cluster = json.loads(out)
    assert alone["logs"] == cluster["logs"] == 20
    assert _answers(alone) == _answers(cluster)
    assert cluster["summary"]["agree"] == sorted(str(p) for p in fleet_logs.glob("*.mcap"))
    assert cluster["summary"]["differ"] == cluster["summary"]["incomplete"] == []


def test_the_summary_names_each_kind_of_log(
    fleet_logs: Path, sim_world: Path, tmp_path: Path, capsys
) -> None:
    """One log cut short among good ones (its bank, attached at the end, given with --bank):
    the summary names it as incomplete; a glob picks the logs."""
    logs = sorted(fleet_logs.glob("*.mcap"))[:3]
    cut = tmp_path / "cut.mcap"
    data = logs[0].read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    code, out, err = run_main(
        ["dock", "--replay", str(logs[1]), str(logs[2]), str(cut), "--jobs", "2",
         "--bank", str(sim_world / "receivers.bank")], capsys,
    )  # fmt: skip
    assert "2 of 3 logs agree" in out and f"incomplete: {cut}" in out, out + err
    code, out, err = run_main(
        ["dock", "--replay", str(fleet_logs / "trial-000[0-2].mcap"), "--json"], capsys
    )
    assert json.loads(out)["logs"] == 3


def test_sim_trials_on_a_local_cluster_are_the_same_trials(sim_world: Path, capsys) -> None:
    base = ["dock", "--sim", str(sim_world), "--trials", "4", "--seed", "9", "--json"]
    code, out, _ = run_main([*base, "--jobs", "1"], capsys)
    alone = json.loads(out)["results"]
    code, out, _ = run_main([*base, "--scheduler", "local:2"], capsys)
    cluster = json.loads(out)["results"]
    assert [r["code"] for r in alone] == [r["code"] for r in cluster]
    assert [r["misalignment"] for r in alone] == [r["misalignment"] for r in cluster]


def test_a_bad_scheduler_is_one_clear_error(sim_world: Path, capsys) -> None:
    for address, says in (("local:x", "local:N"), ("http://x", "tcp://HOST:PORT")):
        code, out, err = run_main(
            ["dock", "--sim", str(sim_world), "--trials", "2", "--scheduler", address], capsys
        )
        assert code == 2 and says in err and "Traceback" not in err, err
