"""The manifest every job writes beside its output: round trip, and one-line refusals of damaged ones."""

import json

import pytest

from vestim.errors import InputError
from vestim.io.manifest import MANIFEST_NAME, Manifest, manifest_path, read_manifest, write_manifest


def _manifest(**changes):
    values = dict(job="compare", files={"comparison": "comparison.csv"}, command="vestim compare paper", vehicle_source="<default vehicle>",
                  vehicle_toml="[vehicle]\nmass = 1500.0\n", settings={"source": "paper", "dt": 1e-4}, metrics=None)  # fmt: skip
    values.update(changes)
    return Manifest(**values)


def test_round_trip_keeps_every_field_and_stamps_version_and_time(tmp_path):
    import vestim

    written = write_manifest(tmp_path, _manifest())
    assert written == tmp_path / MANIFEST_NAME
    manifest, folder = read_manifest(tmp_path)
    assert folder == tmp_path
    assert manifest.job == "compare" and manifest.files == {"comparison": "comparison.csv"}
    assert manifest.settings == {"source": "paper", "dt": 1e-4} and manifest.command == "vestim compare paper"
    assert manifest.vestim_version == vestim.__version__
    assert manifest.created.endswith("+00:00")


def test_an_estimate_manifest_sits_beside_the_estimate(tmp_path):
    estimate = tmp_path / "drive_estimate.csv"
    estimate.write_text("t\n0\n")
    written = write_manifest(estimate, _manifest(job="estimate", files={"estimate": estimate.name}))
    assert written == tmp_path / "drive_estimate.manifest.json"
    assert manifest_path(estimate) == written and manifest_path(written) == written
    assert read_manifest(estimate)[0].job == "estimate"


@pytest.mark.parametrize(
    "damage, message",
    [
        (None, "not a vestim output"),
        ("{not json", "not JSON"),
        ('{"format": "something-else", "version": 1}', "not a vestim manifest"),
        ("version", "manifest version 99"),
        ("missing", "missing key 'files'"),
        ("type", "key 'settings' has the wrong type"),
        ("job", "unknown job 'paint'"),
        ("escape", "files.comparison must be a file name inside the output"),
    ],
)
def test_damaged_manifests_are_refused_in_one_line(tmp_path, damage, message):
    if damage is not None:
        data = {"format": "vestim-output", "version": 1, **_manifest().__dict__}
        if damage == "version":
            data["version"] = 99
        elif damage == "missing":
            del data["files"]
        elif damage == "type":
            data["settings"] = [1, 2]
        elif damage == "job":
            data["job"] = "paint"
        elif damage == "escape":
            data["files"] = {"comparison": "../../etc/passwd"}
        text = damage if damage.startswith("{") else json.dumps(data)
        (tmp_path / MANIFEST_NAME).write_text(text)
    with pytest.raises(InputError) as raised:
        read_manifest(tmp_path)
    assert message in str(raised.value) and "\n" not in str(raised.value)


def test_a_path_that_does_not_exist_is_named(tmp_path):
    with pytest.raises(InputError, match="no such file or folder"):
        read_manifest(tmp_path / "nowhere")


@pytest.mark.parametrize(
    "changes, message",
    [
        ({"settings": {"log": 5}}, "settings.log must be text, got 5"),
        ({"settings": {"t_from": "soon"}}, "settings.t_from must be a finite number"),
        ({"settings": {"split": True}}, "settings.split must be a finite number"),
        ({"metrics": {"rmse": 5}}, "metrics.rmse must be a table"),
        ({"metrics": {"max_abs_error": {"vy": [1]}}}, "metrics.max_abs_error.vy must be a finite number"),
        ({"metrics": {"t_from": "x"}}, "metrics.t_from must be a finite number"),
        ({"files": {"bad\nrole": "/etc/passwd"}}, "files.bad\\nrole must be a file name inside the output"),
        ({"job": "paint\nx"}, "unknown job 'paint\\nx'"),
    ],
)
def test_the_values_a_reader_uses_have_their_types_checked_in_one_line(tmp_path, changes, message):
    data = {"format": "vestim-output", "version": 1, **_manifest().__dict__, **changes}
    (tmp_path / MANIFEST_NAME).write_text(json.dumps(data))
    with pytest.raises(InputError) as raised:
        read_manifest(tmp_path)
    assert message in str(raised.value) and "\n" not in str(raised.value) and str(tmp_path / MANIFEST_NAME) in str(raised.value)


@pytest.mark.parametrize("text, message", [("[" * 100_000, "nested too deeply"), ('{"a": ' + "1" * 5000 + "}", "not JSON vestim reads"), (b"\xff\xfe", "not UTF-8")])
def test_json_the_reader_chokes_on_is_one_line(tmp_path, text, message):
    path = tmp_path / MANIFEST_NAME
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    with pytest.raises(InputError, match=message):
        read_manifest(tmp_path)


def test_a_folder_with_a_newline_in_its_name_is_shown_escaped(tmp_path):
    folder = tmp_path / "out\nput"
    folder.mkdir()
    with pytest.raises(InputError) as raised:
        read_manifest(folder)
    assert "out\\nput" in str(raised.value) and "\n" not in str(raised.value)


def test_a_manifest_that_links_out_of_its_folder_is_refused(tmp_path):
    elsewhere = tmp_path / "elsewhere"
    write_manifest(elsewhere, _manifest())
    out = tmp_path / "out"
    out.mkdir()
    (out / MANIFEST_NAME).symlink_to(elsewhere / MANIFEST_NAME)
    with pytest.raises(InputError, match="a link to a file outside its folder"):
        read_manifest(out)
