"""`vestim examples DIR`: the shipped example files copied out, never over a file of the user's."""

from pathlib import Path

from conftest import run_cli

ROOT = Path(__file__).resolve().parents[2]


def test_every_example_of_the_repository_is_shipped_and_copied(tmp_path, capsys):
    code, out, err = run_cli(capsys, "examples", tmp_path / "mine")
    assert code == 0 and err == ""
    expected = sorted(path.relative_to(ROOT / "examples") for suffix in ("toml", "dbc", "blf") for path in (ROOT / "examples").glob(f"*/*.{suffix}"))
    copied = sorted(path.relative_to(tmp_path / "mine") for path in (tmp_path / "mine").rglob("*") if path.is_file())
    assert copied == expected and len(expected) == 9
    for relative in expected:
        assert (tmp_path / "mine" / relative).read_bytes() == (ROOT / "examples" / relative).read_bytes()
    assert out.strip() == f"9 example files in {tmp_path / 'mine'}"


def test_a_file_that_exists_is_never_replaced(tmp_path, capsys):
    mine = tmp_path / "mine" / "columns" / "can.toml"
    mine.parent.mkdir(parents=True)
    mine.write_text("# my own column map\n")
    code, out, err = run_cli(capsys, "examples", tmp_path / "mine")
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and "can.toml: exists already (and 0 more); nothing written" in err
    assert mine.read_text() == "# my own column map\n"
    assert [path.name for path in (tmp_path / "mine").rglob("*") if path.is_file()] == ["can.toml"]  # nothing else written


def test_a_file_as_the_folder_is_one_line(tmp_path, capsys):
    target = tmp_path / "a-file"
    target.write_text("x")
    code, out, err = run_cli(capsys, "examples", target)
    assert code == 2 and err.count("\n") == 1 and "is a file, not a folder" in err
    assert target.read_text() == "x"


def test_the_help_shows_an_example(capsys):
    code, out, _ = run_cli(capsys, "examples", "--help")
    assert code == 0 and "Example:" in out and "vestim examples examples" in out
