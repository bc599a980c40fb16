"""The output folder rules (noe.sim.run_folder): never replace what is not a noe run, lock, write whole."""

from __future__ import annotations

import json

import pytest

from noe.errors import ConfigError
from noe.sim.run_folder import RUN_FORMAT, RunFolder, check_target, is_noe_run


def _user_folder(path):
    path.mkdir()
    (path / "thesis.tex").write_text("\\documentclass{article}")
    (path / "figures").mkdir()
    (path / "figures" / "a.pdf").write_bytes(b"%PDF")
    return path


def _run_folder(path, marker=True):
    path.mkdir()
    doc = {"format": RUN_FORMAT} if marker else {}
    (path / "summary.json").write_text(json.dumps({**doc, "status": "reached_goal", "settings": {}}))
    (path / "trajectory.csv").write_text("t\n0\n")
    (path / "altitude.png").write_bytes(b"\x89PNG")
    return path


def _snapshot(path):
    return sorted((str(p.relative_to(path)), p.read_bytes() if p.is_file() else None) for p in path.rglob("*"))


def test_a_folder_of_user_files_is_refused_and_left_untouched(tmp_path):
    user = _user_folder(tmp_path / "mine")
    before = _snapshot(user)
    with pytest.raises(ConfigError, match="not a noe run.*--force"):
        RunFolder(user)
    assert _snapshot(user) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine"]  # nothing beside it either


def test_force_replaces_a_user_folder_but_never_one_holding_an_input(tmp_path):
    user = _user_folder(tmp_path / "mine")
    dem = user / "n46.dt0"
    dem.write_bytes(b"DTED")
    with pytest.raises(ConfigError, match="holds an input of this flight"):
        RunFolder(user, force=True, inputs=[str(dem)])
    assert dem.exists()
    (user / "n46.dt0").unlink()
    with RunFolder(user, force=True) as folder:
        (folder.staging / "summary.json").write_text("{}")
        folder.commit()
    assert sorted(p.name for p in user.iterdir()) == ["summary.json"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine"]  # no hidden leftovers


def test_the_current_folder_and_a_file_are_refused(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "keep.txt").write_text("x")
    for out in (".", str(tmp_path), ".."):
        with pytest.raises(ConfigError, match="current folder"):
            RunFolder(out, force=True)
    with pytest.raises(ConfigError, match="not a folder"):
        RunFolder("keep.txt")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep.txt"]


def test_an_earlier_run_is_recognised_and_replaced_whole(tmp_path):
    old = _run_folder(tmp_path / "run")
    assert is_noe_run(old)
    legacy = _run_folder(tmp_path / "legacy", marker=False)  # written before the format marker
    assert is_noe_run(legacy)
    (old / "notes.txt").write_text("mine")  # a user's file inside a run makes it the user's
    assert not is_noe_run(old)
    with pytest.raises(ConfigError, match="not a noe run"):
        check_target(old)
    (old / "notes.txt").unlink()
    with RunFolder(old) as folder:
        (folder.staging / "summary.json").write_text(json.dumps({"format": RUN_FORMAT}))
        assert (old / "trajectory.csv").exists()  # the old run stays until the new one is complete
        folder.commit()
    assert sorted(p.name for p in old.iterdir()) == ["summary.json"]


def test_an_interrupted_write_leaves_the_old_run_and_no_staging(tmp_path):
    old = _run_folder(tmp_path / "run")
    before = _snapshot(old)
    with pytest.raises(KeyboardInterrupt):
        with RunFolder(old) as folder:
            (folder.staging / "summary.json").write_text("{}")
            raise KeyboardInterrupt
    assert _snapshot(old) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_a_second_writer_is_refused_while_the_first_holds_the_folder(tmp_path):
    with RunFolder(tmp_path / "run"):
        with pytest.raises(ConfigError, match="another noe run is writing"):
            RunFolder(tmp_path / "run").claim()
    with RunFolder(tmp_path / "run") as again:  # released: free again
        assert again.staging.exists()


def test_an_unwritable_location_is_refused_even_as_root(tmp_path):
    """A path below a regular file cannot be created by anyone (root included)."""
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(ConfigError, match="cannot be written"):
        RunFolder(blocker / "run").claim()
