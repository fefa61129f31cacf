"""The CLI frame: --help on every command, --json, user errors without tracebacks."""

import json
import subprocess
import sys

import pytest

from correlate.cli import build_parser, main

COMMANDS = sorted(build_parser()[1])


def test_every_command_has_help(capsys):
    for name in COMMANDS:
        with pytest.raises(SystemExit) as e:
            main([name, "--help"])
        assert e.value.code == 0
        out = capsys.readouterr().out
        assert "--json" in out, name


def test_top_level_help_lists_commands(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    out = capsys.readouterr().out
    for name in COMMANDS:
        assert name in out


def test_user_error_exits_2_without_traceback(tmp_path):
    missing = tmp_path / "nope.csv"
    proc = subprocess.run(
        [sys.executable, "-m", "correlate.cli", "inspect", str(missing)], capture_output=True, text=True
    )
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert str(missing) in proc.stderr and proc.stderr.startswith("error: ")


def test_user_error_as_json(tmp_path, capsys):
    missing = tmp_path / "nope.csv"
    assert main(["inspect", str(missing), "--json"]) == 2
    payload = json.loads(capsys.readouterr().out)
    assert payload["source"] == str(missing) and payload["error"]


def test_a_closed_pipe_is_quiet():
    # `correlate presets --json | head -0`: the reader closes the pipe before anything is written
    proc = subprocess.Popen(
        [sys.executable, "-m", "correlate.cli", "presets", "--json"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    proc.stdout.close()
    err = proc.stderr.read().decode()
    assert proc.wait() == 0
    assert "Traceback" not in err and "BrokenPipeError" not in err, err
