"""The output rule (ftc_pin/_outputs.py): atomic writes, the manifest, --force on one's own files only.

Each test builds a folder by hand and states what must be on disk afterwards,
byte for byte; nothing here runs a simulation.
"""

from __future__ import annotations

import errno
import hashlib
import json
import os

import pytest

from ftc_pin._outputs import MANIFEST, OutputFolder, atomic_write, write_text
from ftc_pin.exceptions import OutputPathError, WriteFailed


def listing(folder):
    return sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*"))


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path):
    """A writer that fails half-way (disk full): the earlier file is intact, no temp file remains."""
    target = tmp_path / "gains.toml"
    target.write_text("old")

    def full_disk(tmp):
        tmp.write_text("half")
        raise OSError(errno.ENOSPC, "No space left on device")

    with pytest.raises(WriteFailed, match="No space left") as info:
        atomic_write(target, full_disk)
    assert info.value.exit_code == 1 and isinstance(info.value, OSError)
    assert target.read_text() == "old" and listing(tmp_path) == ["gains.toml"]


def test_a_zero_byte_write_is_a_failure_not_a_file(tmp_path):
    """A writer that writes nothing (savefig on a full disk) leaves no 0-byte file."""
    with pytest.raises(WriteFailed, match="0 bytes"):
        atomic_write(tmp_path / "fig.png", lambda tmp: None)
    assert listing(tmp_path) == []


def test_written_files_get_the_umask_permissions(tmp_path):
    """mkstemp makes 0600 files; the output has what open() would give (0666 & ~umask)."""
    mask = os.umask(0o022)
    os.umask(mask)
    path = write_text(tmp_path / "a.json", "{}")
    assert path.stat().st_mode & 0o777 == 0o666 & ~mask


def test_manifest_lists_what_the_command_wrote(tmp_path):
    """Inside an OutputFolder, each write is recorded with its command, size and mtime."""
    with OutputFolder(tmp_path / "run", command="simulate", names=("metrics.json",)):
        write_text(tmp_path / "run" / "metrics.json", "{}")
    files = json.loads((tmp_path / "run" / MANIFEST).read_text())["files"]
    st = (tmp_path / "run" / "metrics.json").stat()
    assert files == {"metrics.json": {"command": "simulate", "size": st.st_size,
                                      "mtime_ns": st.st_mtime_ns,
                                      "sha256": hashlib.sha256(b"{}").hexdigest()}}


def test_a_users_file_at_a_declared_path_is_refused_with_and_without_force(tmp_path):
    """The user's metrics.json: refused before any work, --force or not; it stays byte-identical."""
    run = tmp_path / "run"
    run.mkdir()
    (run / "metrics.json").write_bytes(b"mine")
    for force in (False, True):
        with pytest.raises(OutputPathError, match="not written by ftc-pin"):
            OutputFolder(run, command="simulate", names=("metrics.json",), force=force,
                         require_empty=True)
    assert (run / "metrics.json").read_bytes() == b"mine" and listing(run) == ["metrics.json"]


def test_a_file_changed_after_ftc_pin_wrote_it_is_the_users(tmp_path):
    """An output the user edited since (size or mtime differ from the manifest) is not replaced."""
    run = tmp_path / "run"
    with OutputFolder(run, command="simulate", names=("metrics.json",)):
        write_text(run / "metrics.json", "{}")
    (run / "metrics.json").write_text('{"my": "notes"}')
    with pytest.raises(OutputPathError, match="changed since"):
        OutputFolder(run, command="simulate", names=("metrics.json",), force=True)


def test_another_commands_file_is_not_replaced(tmp_path):
    """summary.json written by `campaign` is not `study pareto`'s to replace."""
    out = tmp_path / "out"
    with OutputFolder(out, command="campaign", names=("summary.json",), resume=True):
        write_text(out / "summary.json", "{}")
    with pytest.raises(OutputPathError, match="written by ftc-pin campaign, not study pareto"):
        OutputFolder(out, command="study pareto", names=("summary.json",), force=True)


def test_force_replaces_own_files_and_removes_only_own_stale_ones(tmp_path):
    """--force: bc.npz rewritten, own old bceso.npz removed, the user's notes and x.npz kept."""
    run = tmp_path / "run"
    with OutputFolder(run, command="simulate", names=("bc.npz", "bceso.npz")):
        write_text(run / "bc.npz", "1")
        write_text(run / "bceso.npz", "1")
    (run / "notes.txt").write_bytes(b"mine")
    (run / "x.npz").write_bytes(b"mine too")
    with pytest.raises(OutputPathError, match="--force"):
        OutputFolder(run, command="simulate", names=("bc.npz",), require_empty=True)
    with OutputFolder(run, command="simulate", names=("bc.npz",), force=True, require_empty=True):
        write_text(run / "bc.npz", "2")
    assert listing(run) == [MANIFEST, "bc.npz", "notes.txt", "x.npz"]
    assert (run / "bc.npz").read_text() == "2" and (run / "notes.txt").read_bytes() == b"mine"


def test_an_undeclared_write_over_a_users_file_is_refused_at_write_time(tmp_path):
    """A name decided during the run (a snapshot) still never replaces a user's file."""
    run = tmp_path / "run"
    (run / "snapshots").mkdir(parents=True)
    (run / "snapshots" / "t.png").write_bytes(b"mine")
    with OutputFolder(run, command="simulate", force=True):
        with pytest.raises(OutputPathError, match="not written by ftc-pin"):
            write_text(run / "snapshots" / "t.png", "x")
    assert (run / "snapshots" / "t.png").read_bytes() == b"mine"


def test_an_undeclared_write_over_a_link_is_refused_and_the_target_kept(tmp_path):
    """snapshots/t.png a link to the user's file outside the folder: refused, link and file kept."""
    run, mine = tmp_path / "run", tmp_path / "mine.png"
    (run / "snapshots").mkdir(parents=True)
    mine.write_bytes(b"mine")
    (run / "snapshots" / "t.png").symlink_to(mine)
    with OutputFolder(run, command="simulate", force=True):
        with pytest.raises(OutputPathError, match="is a symbolic link to"):
            write_text(run / "snapshots" / "t.png", "x")
    assert (run / "snapshots" / "t.png").is_symlink() and mine.read_bytes() == b"mine"


def test_the_output_module_is_a_floor_module():
    """ftc_pin._outputs imports the standard library, ftc_pin.exceptions and ftc_pin._validation only.

    (Checked on its source: importing it still runs the package root, which loads more.)
    """
    import ast

    import ftc_pin._outputs as outputs

    tree = ast.parse(open(outputs.__file__).read())
    imported = {n.name for node in ast.walk(tree) if isinstance(node, ast.Import) for n in node.names}
    imported |= {node.module for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)}
    ours = {m for m in imported if m and m.split(".")[0] == "ftc_pin"}
    assert ours <= {"ftc_pin.exceptions", "ftc_pin._validation"}, ours
    assert not {m for m in imported if m and m.split(".")[0] in ("pinocchio", "numba", "numpy")}


# ------------------------------------------------ a hand-edited manifest is not trusted


def _earlier_run(run):
    """An earlier `simulate` run in ``run`` (bc.npz, bceso.npz) and its manifest."""
    with OutputFolder(run, command="simulate", names=("bc.npz", "bceso.npz")):
        write_text(run / "bc.npz", "1")
        write_text(run / "bceso.npz", "1")
    return json.loads((run / MANIFEST).read_text())


def _edit_manifest(run, **entries):
    data = json.loads((run / MANIFEST).read_text())
    data["files"].update(entries)
    (run / MANIFEST).write_text(json.dumps(data))


def _force_again(run):
    with OutputFolder(run, command="simulate", names=("bc.npz",), force=True, require_empty=True):
        write_text(run / "bc.npz", "2")


def _stat_entry(path, **extra):
    st = path.stat()
    return {"command": "simulate", "size": st.st_size, "mtime_ns": st.st_mtime_ns, **extra}


def test_a_manifest_entry_naming_a_users_file_does_not_let_force_delete_it(tmp_path, caplog):
    """Entries copied from stat (no hash, a wrong hash, "grows") for the user's notes: kept, and said."""
    run = tmp_path / "run"
    _earlier_run(run)
    for name in ("a.txt", "b.txt", "c.txt", "d.txt"):
        (run / name).write_bytes(b"mine " + name.encode())
    _edit_manifest(run, **{"a.txt": _stat_entry(run / "a.txt"),
                           "b.txt": _stat_entry(run / "b.txt", sha256="0" * 64),
                           "c.txt": _stat_entry(run / "c.txt", grows=True),
                           "d.txt": {"command": "simulate", "grows": True}})
    with caplog.at_level("WARNING"):
        _force_again(run)
    assert any("kept a.txt, b.txt, c.txt, d.txt" in r.getMessage() for r in caplog.records)
    assert listing(run) == [MANIFEST, "a.txt", "b.txt", "bc.npz", "c.txt", "d.txt"]
    assert all((run / n).read_bytes() == b"mine " + n.encode()
               for n in ("a.txt", "b.txt", "c.txt", "d.txt"))
    assert set(json.loads((run / MANIFEST).read_text())["files"]) == {"bc.npz"}


def test_a_manifest_entry_outside_the_folder_is_never_deleted(tmp_path):
    """`../x`, an absolute path, `sub/../../x`: the files outside --out and their folder stay."""
    run, away = tmp_path / "run", tmp_path / "away"
    _earlier_run(run)
    away.mkdir()
    (away / "x.txt").write_bytes(b"mine")
    (tmp_path / "y.txt").write_bytes(b"mine too")
    entry = _stat_entry(away / "x.txt", grows=True, sha256=hashlib.sha256(b"mine").hexdigest())
    _edit_manifest(run, **{"../away/x.txt": entry, str(away / "x.txt"): entry,
                           "sub/../../y.txt": _stat_entry(tmp_path / "y.txt", grows=True)})
    _force_again(run)
    assert (away / "x.txt").read_bytes() == b"mine" and (tmp_path / "y.txt").read_bytes() == b"mine too"
    assert listing(away) == ["x.txt"]


def test_a_link_in_place_of_ftc_pins_file_is_not_followed_or_removed(tmp_path):
    """bceso.npz replaced by a link to a user's file of the same bytes and time: link and file stay."""
    run = tmp_path / "run"
    _earlier_run(run)
    mine = tmp_path / "mine.npz"
    mine.write_text("1")
    st = (run / "bceso.npz").stat()
    os.utime(mine, ns=(st.st_atime_ns, st.st_mtime_ns))
    (run / "bceso.npz").unlink()
    (run / "bceso.npz").symlink_to(mine)
    _force_again(run)
    assert (run / "bceso.npz").is_symlink() and mine.read_text() == "1"


def test_ftc_pins_own_growing_file_is_still_its_own(tmp_path):
    """A campaign's runs.csv recorded as growing, appended to since: accepted when resuming."""
    out = tmp_path / "c"
    with OutputFolder(out, command="campaign", names=("runs.csv",), resume=True) as folder:
        write_text(out / "runs.csv", "a,b\n")
        folder.record(out / "runs.csv", grows=True)
    with open(out / "runs.csv", "a") as f:
        f.write("1,2\n")
    assert OutputFolder(out, command="campaign", names=("runs.csv",), resume=True).owned("runs.csv")
    (out / "runs.csv").write_text("x,y\n1,2\n")     # the start rewritten: not ftc_pin's any more
    with pytest.raises(OutputPathError, match="runs.csv was not written by ftc-pin"):
        OutputFolder(out, command="campaign", names=("runs.csv",), resume=True)


# ------------------------------------------------------------- symbolic links as outputs


def _cli(argv, capsys):
    from ftc_pin.cli.app import main

    rc = main([str(a) for a in argv])
    captured = capsys.readouterr()
    return rc, captured.out, [ln for ln in captured.err.splitlines() if ln.strip()]


def _sim(out):
    from ftc_pin import two_link_urdf

    return ["simulate", "--urdf", two_link_urdf(), "--duration", "0.05", "--engine", "python",
            "--controller", "bc", "-q", "--out", out]


@pytest.mark.parametrize("force", [[], ["--force"]])
@pytest.mark.parametrize("where", ["out", "under"])
def test_out_at_a_broken_link_is_refused_before_any_work(where, force, tmp_path, capsys):
    """--out LINK (or LINK/run) where LINK points nowhere: one line naming the link and its target."""
    link = tmp_path / "out"
    link.symlink_to(tmp_path / "nowhere")
    rc, out, err = _cli([*_sim(link if where == "out" else link / "run"), *force], capsys)
    assert rc == 2 and len(err) == 1 and out == "", err
    assert f"'{link}'" in err[0] and f"symbolic link to '{tmp_path / 'nowhere'}'" in err[0]
    assert "does not exist" in err[0]
    assert link.is_symlink() and listing(tmp_path) == ["out"]


@pytest.mark.parametrize("name", ["g.toml", "g.json"])
def test_tune_out_at_a_link_is_refused_before_any_work(name, tmp_path, capsys):
    """`tune --out g.toml` with g.toml (or its summary g.json) a link, broken or not: kept, exit 2."""
    for target in (tmp_path / "nowhere.toml", tmp_path / "mine.toml"):
        (tmp_path / "mine.toml").write_text("mine")
        (tmp_path / name).unlink(missing_ok=True)
        (tmp_path / name).symlink_to(target)
        rc, out, err = _cli(["tune", "--paper", "--duration", "0.05", "--controller", "bc",
                             "--generations", "0", "--popsize", "1", "--force",
                             "--out", tmp_path / "g.toml", "-q"], capsys)
        assert rc == 2 and len(err) == 1 and out == "", err
        assert f"symbolic link to '{target}'" in err[0] and name in err[0]
        assert (tmp_path / name).is_symlink() and (tmp_path / "mine.toml").read_text() == "mine"
        assert sorted(p.name for p in tmp_path.iterdir()) == sorted({name, "mine.toml"})


def test_a_link_at_a_declared_path_is_refused_with_force(tmp_path, capsys):
    """run/metrics.json a broken link, --force: refused before the run, the link stays."""
    run = tmp_path / "run"
    run.mkdir()
    (run / "metrics.json").symlink_to(tmp_path / "gone.json")
    rc, out, err = _cli([*_sim(run), "--force"], capsys)
    assert rc == 2 and len(err) == 1 and out == "", err
    assert "metrics.json" in err[0] and "symbolic link to" in err[0] and "gone.json" in err[0]
    assert (run / "metrics.json").is_symlink() and listing(run) == ["metrics.json"]
