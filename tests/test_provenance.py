"""Every committed result file records the command, settings, ftc_pin version and commit that made it."""

from __future__ import annotations

import json
import re
import subprocess
from pathlib import Path

import pytest

from ftc_pin.exceptions import ProvenanceMissing, ResultFileError
from ftc_pin.provenance import (
    PROVENANCE_FILE,
    REQUIRED_KEYS,
    command_line,
    markdown_note,
    publish,
    read_provenance,
    record_for,
    write_provenance,
)

pytestmark = pytest.mark.compat  # run at the newest and lowest allowed versions in CI (.ci/run)

ROOT = Path(__file__).resolve().parents[1]


def _written(path, data, command="campaign"):
    """``path`` written as an ftc_pin command writes it: atomically, listed in its folder's manifest."""
    from ftc_pin._outputs import OutputFolder, write_bytes

    with OutputFolder(path.parent, command=command, names=(path.name,), force=True):
        write_bytes(path, data.encode() if isinstance(data, str) else data)
#: Folders of committed results (every file in them is a result).
RESULT_DIRS = ("results", "docs/studies", "docs/figures")
#: Markdown files whose tables of measured numbers must each carry a provenance note: the
#: README, docs/recovery.md and the write-ups of docs/results/.
RESULT_DOCS = ("README.md", "docs/recovery.md",
               *sorted(p.relative_to(ROOT).as_posix() for p in (ROOT / "docs/results").glob("*.md")))
NOTE = re.compile(r"Provenance: `[^`]+` — ftc_pin \S+, (commit [0-9a-f]{10}|no git commit)")


def _committed(folder: str) -> list[Path]:
    out = subprocess.run(["git", "-C", str(ROOT), "ls-files", folder], capture_output=True,
                         text=True, check=True).stdout.split()
    return [ROOT / p for p in out if Path(p).name != PROVENANCE_FILE]


def test_every_committed_result_file_has_a_complete_record():
    """Each file of results/, docs/studies/, docs/figures/ is named by a record with every key."""
    files = [p for d in RESULT_DIRS for p in _committed(d)]
    assert files, "git ls-files found no committed result file (the suite runs in a git clone)"
    missing, incomplete = [], []
    for path in files:
        rec = record_for(path)
        if rec is None:
            missing.append(str(path.relative_to(ROOT)))
            continue
        absent = [k for k in REQUIRED_KEYS if k not in rec]
        if (absent or not rec["command"].strip() or not isinstance(rec["settings"], dict)
                or "law" not in rec["settings"] or not rec["ftc_pin_version"]
                or not re.fullmatch(r"[0-9a-f]{40}", str(rec["git_commit"]))):
            incomplete.append(f"{path.relative_to(ROOT)}: {absent or rec}")
    assert not missing, f"result files without a provenance record: {missing}"
    assert not incomplete, "\n".join(incomplete)


def test_records_name_only_files_that_exist():
    """A record never vouches for a file that is not there (a stale record after a rename)."""
    for d in RESULT_DIRS:
        for prov in (ROOT / d).rglob(PROVENANCE_FILE):
            for rec in read_provenance(prov.parent):
                for name in rec["files"]:
                    assert (prov.parent / name).is_file(), f"{prov}: {name}"


def test_every_committed_result_under_results_is_vouched_for_by_its_record():
    """A fresh clone has no manifests (.gitignore): ``ftc-pin report results/X`` reads each file
    by its record's SHA-256, so every committed file of results/ must have a matching one."""
    import hashlib

    from ftc_pin._outputs import recorded_digest

    wrong = []
    for path in _committed("results"):
        digest, _ = recorded_digest(path)
        if digest != hashlib.sha256(path.read_bytes()).hexdigest():
            wrong.append(f"{path.relative_to(ROOT)}: recorded {digest}")
    assert not wrong, "\n".join(wrong)


def _tables(lines):
    i = 0
    while i < len(lines):
        if lines[i].startswith("|"):
            j = i
            while j < len(lines) and lines[j].startswith("|"):
                j += 1
            yield i, j
            i = j
        else:
            i += 1


def test_every_table_of_measured_numbers_in_the_docs_carries_a_provenance_note():
    """A README/docs table with a decimal number in its body is followed by a provenance note."""
    bad = []
    for doc in RESULT_DOCS:
        lines = (ROOT / doc).read_text(encoding="utf-8").splitlines()
        for start, end in _tables(lines):
            if not any(re.search(r"\d\.\d", row) for row in lines[start + 2:end]):
                continue     # a table of words or codes, not of measurements
            after = [x for x in lines[end:end + 4] if x.strip()][:1]
            if not (after and NOTE.search(after[0])):
                bad.append(f"{doc}:{start + 1} {lines[start][:60]}")
    assert not bad, "tables of results without a provenance note right after them:\n" + "\n".join(bad)


def test_the_survey_write_up_table_is_the_committed_survey():
    """docs/results/survey.md's table is results/survey/survey.md's first one, the per-source
    summary, row for row (no hand-kept copy; the per-arm table stays in that file)."""
    readme = (ROOT / "docs/results/survey.md").read_text(encoding="utf-8")
    lines = (ROOT / "results/survey/survey.md").read_text(encoding="utf-8").splitlines()
    tables = ["\n".join(lines[start:end]) for start, end in _tables(lines)]
    assert tables and tables[0] in readme


def test_write_record_replace_and_find(tmp_path):
    """write_provenance records the files; a second command's record replaces only its files."""
    for name in ("a.csv", "a.png", "b.csv"):
        (tmp_path / name).write_text("x")
    write_provenance(tmp_path, [tmp_path / "a.csv", "a.png"], command="ftc-pin x",
                     settings={"law": "strict", "seed": 1})
    write_provenance(tmp_path, ["b.csv", "a.png"], command="ftc-pin y", settings={"law": "default"})
    data = json.loads((tmp_path / PROVENANCE_FILE).read_text())
    assert [r["files"] for r in data["records"]] == [["a.csv"], ["a.png", "b.csv"]]
    rec = record_for(tmp_path / "a.csv")
    assert rec["command"] == "ftc-pin x" and rec["settings"] == {"law": "strict", "seed": 1}
    assert record_for(tmp_path / "a.png")["command"] == "ftc-pin y"
    assert all(k in rec for k in REQUIRED_KEYS)
    head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True,
                          text=True).stdout.strip()
    assert rec["git_commit"] == (head or None)


def test_publish_carries_the_record_and_refuses_a_file_without_one(tmp_path):
    """publish copies a file with its record; a file without a record is refused in one message."""
    src, dst = tmp_path / "run" / "envelope.png", tmp_path / "figures" / "envelope_paper.png"
    src.parent.mkdir()
    _written(src, b"png")
    write_provenance(src.parent, [src], command="ftc-pin campaign --paper", settings={"law": "d"})
    publish(src, dst)
    assert dst.read_bytes() == b"png"
    rec = record_for(dst)
    assert rec["command"] == "ftc-pin campaign --paper" and "copied from envelope.png" in rec["note"]
    (tmp_path / "run" / "loose.png").write_bytes(b"x")
    with pytest.raises(ProvenanceMissing, match="no provenance record"):
        publish(tmp_path / "run" / "loose.png", tmp_path / "figures" / "loose.png")


def test_command_line_and_markdown_note():
    """The recorded command is what a user types; the note has the version and a 10-digit commit."""
    assert command_line(["/usr/bin/ftc-pin", "survey", "--out", "a b"]) == "ftc-pin survey --out 'a b'"
    assert command_line([str(ROOT / "ftc_pin" / "__main__.py"), "reproduce"]) == "ftc-pin reproduce"
    assert command_line([str(ROOT / "examples" / "x.py"), "--n", "3"]) == "python examples/x.py --n 3"
    note = markdown_note("ftc-pin survey", commit="0123456789abcdef", version="9.9", when="2026-01-01")
    assert note == "Provenance: `ftc-pin survey` — ftc_pin 9.9, commit 0123456789 (2026-01-01)."
    assert NOTE.search(note)


def test_a_markdown_note_names_no_folder_of_the_machine(tmp_path):
    """The note's command reads as a user of the project types it: the result folders it read
    and wrote, outside the project, by their names; a file of the project relative to it."""
    inputs = [str(tmp_path / "m_paper_acc"), str(tmp_path / "m_ur5_acc")]
    command = (f"python {ROOT / 'examples' / 'fault_tolerance_targets.py'} {' '.join(inputs)} "
               f"--out={tmp_path / 'table'}")
    note = markdown_note(command, commit="0123456789abcdef", version="9.9", when="2026-01-01",
                         outputs=tmp_path / "table", inputs=inputs)
    assert note.startswith("Provenance: `python examples/fault_tolerance_targets.py m_paper_acc "
                           "m_ur5_acc --out=table` — ")
    assert str(tmp_path) not in note and str(ROOT) not in note


def test_a_record_vouches_for_its_files_where_their_manifest_did_not_travel(tmp_path):
    """A record lists the SHA-256 of each file the manifest vouched for when it was written
    (a file written by hand beside them gets none); without the manifest (a fresh clone), that
    digest vouches for the file, and for its published copy, until either is edited."""
    from ftc_pin._outputs import MANIFEST, unchanged_since_written

    run = tmp_path / "run"
    run.mkdir()
    _written(run / "table.csv", "a,b\n1,2\n")
    (run / "mine.csv").write_text("by hand\n")
    write_provenance(run, ["table.csv", "mine.csv"], command="ftc-pin campaign --paper")
    rec = record_for(run / "table.csv")
    assert set(rec["sha256"]) == {"table.csv"}
    dst = publish(run / "table.csv", tmp_path / "results" / "table.csv")
    assert set(record_for(dst)["sha256"]) == {"table.csv"}
    for folder in (run, dst.parent):
        (folder / MANIFEST).unlink()
    for path in (run / "table.csv", dst):
        assert unchanged_since_written(path, grown=False) == ("ftc-pin campaign --paper", None)
    assert unchanged_since_written(run / "mine.csv")[0] is None
    with dst.open("a") as fh:
        fh.write("3,4\n")
    command, why = unchanged_since_written(dst)
    assert command is None and "differs from its provenance record's" in why


def test_the_publish_command(tmp_path, capsys):
    """``ftc-pin publish SRC DST``: the file and its record copied, exit 0, one line printed."""
    from ftc_pin.cli.app import main

    src, dst = tmp_path / "run" / "table.md", tmp_path / "results" / "table.md"
    src.parent.mkdir()
    _written(src, "| a |\n")
    write_provenance(src.parent, [src], command="ftc-pin campaign --paper", settings={})
    assert main(["publish", str(src), str(dst)]) == 0
    assert dst.read_text() == "| a |\n" and record_for(dst)["command"] == "ftc-pin campaign --paper"
    assert "published" in capsys.readouterr().out


def test_publish_never_replaces_a_file_it_was_not_asked_to(tmp_path, capsys):
    """A second publish to the same DST is refused (exit 2, one line) until --force; a file
    ftc_pin did not write at DST is refused with --force too and left as it was."""
    from ftc_pin.cli.app import main

    src, dst = tmp_path / "run" / "table.md", tmp_path / "results" / "table.md"
    src.parent.mkdir()
    _written(src, "| a |\n")
    write_provenance(src.parent, [src], command="ftc-pin campaign --paper", settings={})
    assert main(["publish", str(src), str(dst)]) == 0
    _written(src, "| b |\n")
    capsys.readouterr()
    assert main(["publish", str(src), str(dst)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--force" in err and dst.read_text() == "| a |\n"
    assert main(["publish", "--force", str(src), str(dst)]) == 0
    assert dst.read_text() == "| b |\n"
    mine = tmp_path / "results" / "mine.md"
    mine.write_text("my notes\n")
    capsys.readouterr()
    assert main(["publish", "--force", str(src), str(mine)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "never replaces" in err
    assert mine.read_text() == "my notes\n"
    assert [r["files"] for r in read_provenance(dst.parent)] == [["table.md"]]


def test_publish_adds_to_a_record_that_predates_the_manifest(tmp_path):
    """A published folder whose provenance.json was copied there without a manifest (results/)
    takes a new file: the record is added to, the earlier entries kept."""
    src, folder = tmp_path / "run" / "a.md", tmp_path / "results"
    src.parent.mkdir()
    folder.mkdir()
    _written(src, "a\n", command="survey")
    write_provenance(src.parent, [src], command="ftc-pin survey", settings={})
    (folder / "old.md").write_text("old\n")
    (folder / "provenance.json").write_text(json.dumps({"records": [
        {"files": ["old.md"], "command": "ftc-pin study"}]}))
    publish(src, folder / "a.md")
    assert sorted(f for r in read_provenance(folder) for f in r["files"]) == ["a.md", "old.md"]


def _campaign_output(tmp_path, name="table.md", text="| a |\n"):
    src = tmp_path / "run" / name
    src.parent.mkdir(exist_ok=True)
    _written(src, text)
    write_provenance(src.parent, [src], command="ftc-pin campaign --paper", settings={})
    return src


def _publish(argv, capsys):
    from ftc_pin.cli.app import main

    rc = main([str(a) for a in argv])
    captured = capsys.readouterr()
    return rc, captured.out, [ln for ln in captured.err.splitlines() if ln.strip()]


def test_publish_checks_the_record_beside_dst_before_copying(tmp_path, capsys):
    """DST's folder holds the user's own provenance.json: refused (exit 2, one line), nothing copied."""
    src = _campaign_output(tmp_path)
    results = tmp_path / "results"
    results.mkdir()
    (results / PROVENANCE_FILE).write_text("my notes\n")
    rc, out, err = _publish(["publish", src, results / "table.md"], capsys)
    assert rc == 2 and len(err) == 1 and out == "", err
    assert "provenance.json" in err[0] and "not written by ftc-pin" in err[0]
    assert sorted(p.name for p in results.iterdir()) == [PROVENANCE_FILE]
    assert (results / PROVENANCE_FILE).read_text() == "my notes\n"


def test_publish_refuses_a_result_edited_after_ftc_pin_wrote_it(tmp_path, capsys):
    """SRC edited by hand since (its hash differs from the manifest): refused, nothing copied.

    A file with a record but in no manifest (written by hand beside the record) is refused too.
    """
    src = _campaign_output(tmp_path)
    src.write_text("| 0.1 |\n")
    rc, out, err = _publish(["publish", src, tmp_path / "results" / "table.md"], capsys)
    assert rc == 2 and len(err) == 1 and out == "", err
    assert "changed after ftc-pin campaign wrote it" in err[0] and "SHA-256" in err[0]
    assert not (tmp_path / "results").exists()
    loose = tmp_path / "run" / "loose.md"
    loose.write_text("x\n")
    write_provenance(loose.parent, [loose], command="ftc-pin campaign --paper", settings={})
    with pytest.raises(ResultFileError, match="in no .ftc_pin_manifest.json"):
        publish(loose, tmp_path / "results" / "loose.md")
    assert not (tmp_path / "results").exists()


@pytest.mark.parametrize("form", ["slash", "existing"])
def test_publish_into_a_folder_keeps_the_name_and_prints_the_destination(form, tmp_path, capsys):
    """`publish SRC DIR/` (or an existing DIR) publishes DIR/<SRC's name>; the line names that file."""
    src = _campaign_output(tmp_path)
    results = tmp_path / "results"
    if form == "existing":
        results.mkdir()
    rc, out, err = _publish(["publish", src, f"{results}/" if form == "slash" else results], capsys)
    assert rc == 0 and err == [], err
    assert (results / "table.md").read_text() == "| a |\n"
    assert record_for(results / "table.md")["command"] == "ftc-pin campaign --paper"
    assert out.startswith(f"published {results / 'table.md'} (from {src}")


def test_a_record_names_the_core_versions_and_whether_they_are_the_pinned_set(tmp_path):
    """environment(): the installed versions (importlib.metadata), and every core package whose
    version is not the one a constraints file pins, named with both versions."""
    from importlib import metadata

    from ftc_pin.provenance import CORE_PACKAGES, environment

    numpy_version = metadata.version("numpy")
    pins = tmp_path / "constraints.txt"
    pins.write_text(f"numpy=={numpy_version}\npin==0.0.1  # not installed here\n"
                    'scipy==0.0.2; python_version < "3.0"\n')
    env = environment(pins)
    assert set(env["packages"]) == set(CORE_PACKAGES)
    assert env["packages"]["numpy"] == numpy_version
    assert env["constraints"]["differs"] == {"pin": [metadata.version("pin"), "0.0.1"]}
    assert env["constraints"]["matches"] is False
    pins.write_text(f"numpy=={numpy_version}\n")
    assert environment(pins)["constraints"] == {"file": "constraints.txt", "matches": True,
                                                "differs": {}}
    assert environment(tmp_path / "absent.txt")["constraints"] is None
    assert isinstance(env["numpy_cpu_dispatch"], list)


def test_a_constraints_line_that_is_no_requirement_is_said_and_left_out(tmp_path, caplog):
    """An edited constraints file does not stop the command that records its environment."""
    from importlib import metadata

    from ftc_pin.provenance import environment

    pins = tmp_path / "constraints.txt"
    pins.write_text(f"numpy=={metadata.version('numpy')}\nthis is not a requirement!!\n")
    env = environment(pins)
    assert env["constraints"] == {"file": "constraints.txt", "matches": True, "differs": {}}
    assert "constraints.txt:2 is not a requirement" in caplog.text


@pytest.mark.parametrize("text", ['{"records": "old.md"}', '["old.md"]', "{records",
                                  '{"records": [{"files": ["old.md"]}, 3]}'])
def test_publish_refuses_a_record_it_cannot_read_in_one_line(tmp_path, capsys, text):
    """A provenance.json beside DST that is JSON but not a record: exit 2, one line, nothing
    copied, the file left as it was (it used to end in a traceback)."""
    src = _campaign_output(tmp_path)
    results = tmp_path / "results"
    results.mkdir()
    (results / PROVENANCE_FILE).write_text(text)
    rc, out, err = _publish(["publish", src, results / "table.md"], capsys)
    assert rc == 2 and len(err) == 1 and out == "", err
    assert "provenance.json" in err[0], err
    assert sorted(p.name for p in results.iterdir()) == [PROVENANCE_FILE]
    assert (results / PROVENANCE_FILE).read_text() == text
    if "[" in text and "3]" in text:      # a record, by its shape, with an entry that is not
        assert "not a provenance record ftc_pin can read" in err[0], err


def test_a_second_file_published_into_a_folder_needs_no_force(tmp_path, capsys):
    """The folder's provenance.json is added to, never replaced: a second DST beside the first
    is published without --force, and both records are kept."""
    src = _campaign_output(tmp_path)
    results = tmp_path / "results"
    assert _publish(["publish", src, results / "a.md"], capsys)[0] == 0
    rc, out, err = _publish(["publish", src, results / "b.md"], capsys)
    assert rc == 0 and err == [], err
    assert sorted(f for r in read_provenance(results) for f in r["files"]) == ["a.md", "b.md"]


def test_a_tree_moved_under_a_running_command_is_recorded_as_the_start_and_dirty(tmp_path,
                                                                                    monkeypatch):
    """The record names the commit the command started from, and dirty, if HEAD moved since."""
    import ftc_pin.provenance as prov

    heads = iter(["a" * 40 + "\n", "b" * 40 + "\n"])
    monkeypatch.setattr(prov, "_git", lambda *a: next(heads) if a[0] == "rev-parse" else "")
    monkeypatch.setattr(prov, "_STARTED", {})
    prov.remember_start()                       # HEAD = aaa… at the start
    assert prov.git_state() == ("a" * 40, True)   # HEAD = bbb… at the end


def test_the_pick_and_place_write_up_holds_the_committed_leagues():
    """docs/results/pick_and_place.md holds each arm's league.md verbatim (no hand-kept copy)."""
    write_up = (ROOT / "docs/results/pick_and_place.md").read_text(encoding="utf-8")
    for arm in ("ur5", "panda"):
        table = (ROOT / "results/pick_and_place" / arm / "league.md").read_text(encoding="utf-8")
        assert table.strip() in write_up, arm
