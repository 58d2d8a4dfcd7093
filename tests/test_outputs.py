"""Results folders: a run never mixes with another, never touches a user's file, survives a kill."""

import json
import os
import subprocess
import sys

import pytest

from ballbeam_gym.lab.outputs import MARKER, RECORD, ResultsFolder, read_marker

OUTPUTS = ("a.csv", "b.csv", "figures")


def _run(out, files, record=None, **kwargs):
    folder = ResultsFolder(out, tool="test", outputs=OUTPUTS, **kwargs)
    with folder as tmp:
        for name, text in files.items():
            (tmp / name).parent.mkdir(parents=True, exist_ok=True)
            (tmp / name).write_text(text)
        folder.record.update(record or {})
    return folder


def _tree(folder):
    return {
        str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()
    }


def test_a_run_is_written_whole_with_its_record_and_marker(tmp_path):
    out = tmp_path / "results"
    _run(out, {"a.csv": "1\n", "figures/f.png": "x"}, {"command": "a test"})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results"]  # no temporary folder left
    record = json.loads((out / RECORD).read_text())
    assert record["complete"] is True and record["command"] == "a test" and record["tool"] == "test"
    marker = read_marker(out)
    assert marker["project"] == "ballbeam-tsfadsc" and marker["format"] == 1
    assert marker["files"] == ["a.csv", "figures/f.png", RECORD]


@pytest.mark.parametrize(
    "error", [RuntimeError("a failed run"), KeyboardInterrupt(), SystemExit(143)]
)
def test_a_failed_or_interrupted_run_leaves_the_earlier_one_untouched(tmp_path, error):
    out = tmp_path / "results"
    _run(out, {"a.csv": "earlier\n"})
    before = _tree(out)
    with pytest.raises(type(error)), ResultsFolder(out, tool="test", outputs=OUTPUTS) as tmp:
        (tmp / "a.csv").write_text("half written\n")
        raise error
    assert _tree(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results"]


def test_a_second_run_replaces_the_files_of_the_first(tmp_path, capsys):
    out = tmp_path / "results"
    _run(out, {"a.csv": "first\n", "b.csv": "only in the first run\n"})
    _run(out, {"a.csv": "second\n"})
    assert sorted(_tree(out)) == [MARKER, "a.csv", RECORD]  # the first run's b.csv was its own
    assert (out / "a.csv").read_text() == "second\n"
    assert "replaced the earlier results" in capsys.readouterr().err


def test_a_run_json_of_another_tool_does_not_make_a_folder_ours(tmp_path):
    """The issue's attack: {"tool": "other"} in run.json and the user's notes.txt beside it."""
    out = tmp_path / "f"
    out.mkdir()
    (out / "run.json").write_text('{"tool":"other"}')
    (out / "notes.txt").write_text("notes")
    before = _tree(out)
    with pytest.raises(ValueError, match=f"no {MARKER} marker.*notes.txt"):
        ResultsFolder(out, tool="test", outputs=OUTPUTS)
    # --overwrite writes beside the user's files, but never replaces their run.json
    with pytest.raises(ValueError, match=r"holds \['run.json'\], which this run writes"):
        ResultsFolder(out, tool="test", outputs=OUTPUTS, overwrite=True)
    assert _tree(out) == before


def test_overwrite_writes_beside_the_users_files_and_replaces_only_the_projects(tmp_path):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "thesis.tex").write_text("precious")
    (out / "figures").mkdir()
    (out / "figures" / "drawn-by-hand.svg").write_text("mine too")
    with pytest.raises(ValueError, match=r"thesis\.tex"):
        ResultsFolder(out, tool="test", outputs=OUTPUTS)
    _run(out, {"a.csv": "1\n", "b.csv": "2\n", "figures/f.png": "x"}, overwrite=True)
    assert (out / "thesis.tex").read_text() == "precious"
    assert (out / "figures" / "drawn-by-hand.svg").read_text() == "mine too"
    # a second run: the project's earlier files go, the user's stay
    with pytest.raises(ValueError, match="not write"):
        ResultsFolder(out, tool="test", outputs=OUTPUTS)  # still the user's folder
    _run(out, {"a.csv": "3\n"}, overwrite=True)
    assert sorted(_tree(out)) == [
        MARKER,
        "a.csv",
        "figures/drawn-by-hand.svg",
        RECORD,
        "thesis.tex",
    ]
    assert read_marker(out)["files"] == ["a.csv", RECORD]


def test_a_file_added_to_a_run_makes_it_no_longer_purely_ours(tmp_path):
    out = tmp_path / "results"
    _run(out, {"a.csv": "1\n", "figures/f.png": "x"})
    (out / "figures" / "note.txt").write_text("added by the user")
    with pytest.raises(ValueError, match=r"files this project did not write \(figures/note.txt\)"):
        ResultsFolder(out, tool="test", outputs=OUTPUTS)
    _run(out, {"a.csv": "2\n"}, overwrite=True)
    assert (out / "figures" / "note.txt").read_text() == "added by the user"
    assert not (out / "figures" / "f.png").exists()


def test_a_file_is_never_a_results_folder(tmp_path):
    a_file = tmp_path / "notes.txt"
    a_file.write_text("x")
    for overwrite in (False, True):
        with pytest.raises(ValueError, match="is an existing file"):
            ResultsFolder(a_file, tool="test", outputs=OUTPUTS, overwrite=overwrite)
    assert a_file.read_text() == "x"


def test_a_training_run_is_not_replaced_without_overwrite(tmp_path):
    out = tmp_path / "run"
    _run(out, {"a.csv": "1\n"})
    with pytest.raises(ValueError, match="earlier test run"):
        ResultsFolder(out, tool="test", outputs=OUTPUTS, replace_earlier=False)
    _run(out, {"b.csv": "2\n"}, replace_earlier=False, overwrite=True)
    assert sorted(_tree(out)) == [MARKER, "b.csv", RECORD]


def test_a_symlink_is_resolved_and_stays_a_link(tmp_path):
    target = tmp_path / "target"
    link = tmp_path / "link"
    link.symlink_to(target, target_is_directory=True)
    _run(link, {"a.csv": "1\n"})
    _run(link, {"a.csv": "2\n"})
    assert link.is_symlink() and (target / "a.csv").read_text() == "2\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link", "target"]  # no stray .old


def test_dot_is_the_current_folder_and_leaves_nothing_behind(tmp_path, monkeypatch):
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    _run(".", {"a.csv": "1\n"})
    _run(".", {"a.csv": "2\n"})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["work"]
    assert (
        sorted(_tree(work)) == [MARKER, "a.csv", RECORD] and (work / "a.csv").read_text() == "2\n"
    )


def test_an_unwritable_place_is_refused_before_any_work():
    with pytest.raises(ValueError, match="cannot be written"):
        ResultsFolder("/proc/ballbeam-results", tool="test", outputs=OUTPUTS)


def test_the_run_may_write_only_what_its_tool_declares(tmp_path):
    out = tmp_path / "results"
    with pytest.raises(RuntimeError, match="did not declare"):
        with ResultsFolder(out, tool="test", outputs=OUTPUTS) as tmp:
            (tmp / "surprise.txt").write_text("x")
    assert not out.exists() and list(tmp_path.iterdir()) == []


def _dead_pid():
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_what_a_killed_run_left_is_cleaned_and_a_half_replaced_run_put_back(tmp_path):
    out = tmp_path / "results"
    _run(out, {"a.csv": "earlier\n"})
    earlier = _tree(out)
    pid = _dead_pid()
    # killed while writing: its temporary folder stays behind
    tmp = tmp_path / f".results.tmp-{pid}"
    tmp.mkdir()
    (tmp / ".ballbeam-tsfadsc.tmp").write_text("x")
    (tmp / "a.csv").write_text("half\n")
    # killed between moving the earlier run aside and moving the new one in
    os.rename(out, tmp_path / f".results.old-{pid}")
    folder = ResultsFolder(out, tool="test", outputs=OUTPUTS)
    assert _tree(out) == earlier  # put back before anything else
    with folder as new:
        (new / "a.csv").write_text("new\n")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results"]
    # a folder of the same pattern that is not the project's is left alone
    foreign = tmp_path / f".results.tmp-{pid}"
    foreign.mkdir()
    (foreign / "x").write_text("someone else's")
    _run(out, {"a.csv": "again\n"})
    assert (foreign / "x").read_text() == "someone else's"
