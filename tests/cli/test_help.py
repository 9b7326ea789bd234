"""Every command teaches with --help, and the top level starts without OpenCV."""

from __future__ import annotations

import subprocess
import sys

import click
from click.testing import CliRunner

from tropha_cli.cli import tropha


def _all_commands(
    group: click.Group, ctx: click.Context, prefix: list[str]
) -> list[tuple[list[str], click.Command]]:
    found = []
    for name in group.list_commands(ctx):
        command = group.get_command(ctx, name)
        assert command is not None, name
        found.append(([*prefix, name], command))
        if isinstance(command, click.Group):
            found += _all_commands(command, ctx, [*prefix, name])
    return found


def test_help_for_every_command() -> None:
    ctx = click.Context(tropha)
    commands = _all_commands(tropha, ctx, [])
    assert ["bank", "build"] in [path for path, _ in commands]
    for path, command in commands:
        result = CliRunner().invoke(tropha, [*path, "--help"], catch_exceptions=False)
        assert result.exit_code == 0, (path, result.output)
        assert "Usage:" in result.output
        # A help page teaches: what the command does, and what each option means.
        assert (command.help or "").strip(), f"{' '.join(path)} has no help text"
        # (hidden options are not shown: option groups' titles are such)
        shown = [p for p in command.params if isinstance(p, click.Option) and not p.hidden]
        bare = [p.name for p in shown if not p.help]
        assert not bare, f"{' '.join(path)}: options without help: {bare}"


def test_top_level_help_and_version_do_not_import_opencv() -> None:
    code = (
        "import sys\n"
        "from tropha_cli.cli import main\n"
        "try:\n    main(['--help'])\nexcept SystemExit:\n    pass\n"
        "assert 'cv2' not in sys.modules, 'tropha --help imported OpenCV'\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, capture_output=True)
    out = subprocess.run(
        [sys.executable, "-m", "tropha_cli", "--version"],
        check=True,
        capture_output=True,
        text=True,
    )
    assert "tropha, version" in out.stdout


def test_exit_code_of_ctx_exit_is_kept() -> None:
    """main() must not turn a command's ctx.exit(n) into success."""
    import pytest

    from tropha_cli.cli import main

    @tropha.command(name="_exit3")
    @click.pass_context
    def _exit3(ctx: click.Context) -> None:
        ctx.exit(3)

    try:
        with pytest.raises(SystemExit) as done:
            main(["_exit3"])
        assert done.value.code == 3
    finally:
        tropha.commands.pop("_exit3", None)


def test_no_help_page_imports_opencv() -> None:
    """Every command module imports OpenCV inside its commands, so --help starts fast everywhere."""
    code = (
        "import sys\n"
        "import click\n"
        "from click.testing import CliRunner\n"
        "from tropha_cli.cli import tropha\n"
        "ctx = click.Context(tropha)\n"
        "def walk(group, prefix):\n"
        "    for name in group.list_commands(ctx):\n"
        "        command = group.get_command(ctx, name)\n"
        "        yield [*prefix, name]\n"
        "        if isinstance(command, click.Group):\n"
        "            yield from walk(command, [*prefix, name])\n"
        "for path in list(walk(tropha, [])):\n"
        "    assert CliRunner().invoke(tropha, [*path, '--help']).exit_code == 0, path\n"
        "    assert 'cv2' not in sys.modules, f'tropha {\" \".join(path)} --help imported OpenCV'\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr


def test_commands_on_image_files_default_to_the_image_file_budget() -> None:
    """Issue 9: an image file is not a live frame; its marker search gets calibrate's 2 s."""
    from tropha_cli.vision.budgets import IMAGE_FILE_TIMEOUT_MS

    for path in (["marker", "pose"], ["dock", "train"], ["dock", "offset"]):
        result = CliRunner().invoke(tropha, [*path, "--help"], catch_exceptions=False)
        assert "--timeout-ms" in result.output, path
        assert f"default: {IMAGE_FILE_TIMEOUT_MS:g}" in " ".join(result.output.split()), path
