"""The command line's printer: every error and warning it prints is one line, whatever the user's text holds."""

import importlib
import warnings

import pytest

from vestim.cli.main import main
from vestim.errors import InputError, VestimWarning, shown


def test_shown_escapes_control_characters_and_keeps_letters():
    assert shown("logs/a\nb\tc.csv") == "logs/a\\nb\\tc.csv"
    assert shown("fahrt/übung é.csv") == "fahrt/übung é.csv"
    assert shown("x\x00y\x1bz") == "x\\x00y\\x1bz"


def test_a_path_with_a_newline_is_one_line(tmp_path, capsys):
    log = tmp_path / "bad\nname.csv"
    with pytest.raises(SystemExit) as exiting:
        main(["estimate", str(log), "--vehicle", str(tmp_path / "car\n.toml"), "--out", str(tmp_path / "out")])
    assert exiting.value.code == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("vestim: error:"), lines
    assert "\\n" in lines[0]
    assert not (tmp_path / "out").exists()


def test_a_library_error_with_a_newline_is_printed_on_one_line(monkeypatch, capsys):
    cli_main = importlib.import_module("vestim.cli.main")

    def raising(**_):
        raise InputError("first\nsecond")

    monkeypatch.setattr(cli_main.cli, "main", raising)
    with pytest.raises(SystemExit) as exiting:
        main(["scenarios"])
    assert exiting.value.code == 2
    assert capsys.readouterr().err == "vestim: error: first\\nsecond\n"


def test_a_warning_with_a_newline_is_printed_on_one_line(monkeypatch, capsys):
    cli_main = importlib.import_module("vestim.cli.main")

    def warning(**_):
        warnings.warn("look\nhere", VestimWarning)

    monkeypatch.setattr(cli_main.cli, "main", warning)
    main(["scenarios"])
    assert capsys.readouterr().err == "vestim: warning: look\\nhere\n"
