"""Safe writes: whole files replace a link planted at their name instead of writing through it,
results are never appended through a link, and a failed write leaves nothing behind."""

import os
from pathlib import Path

import pytest

from activenav.app.cli import main
from activenav.io import atomic


def test_write_replaces_a_planted_link_and_leaves_its_target_alone(tmp_path):
    outside = tmp_path / "outside.txt"
    outside.write_text("precious")
    out = tmp_path / "out"
    out.mkdir()
    (out / "summary.md").symlink_to(outside)
    atomic.write_text(out / "summary.md", "table")
    assert outside.read_text() == "precious"
    assert not (out / "summary.md").is_symlink() and (out / "summary.md").read_text() == "table"
    assert sorted(p.name for p in out.iterdir()) == ["summary.md"]  # no temporary file left


def test_written_files_get_the_usual_permissions(tmp_path):
    mask = os.umask(0o022)
    try:
        atomic.write_text(tmp_path / "summary.md", "x")
    finally:
        os.umask(mask)
    assert (tmp_path / "summary.md").stat().st_mode & 0o777 == 0o644  # not mkstemp's 0600


def test_a_replaced_file_keeps_its_mode(tmp_path):
    path = tmp_path / "checkpoint.pt"
    path.write_bytes(b"old")
    path.chmod(0o600)
    atomic.write_bytes(path, b"new")
    assert path.read_bytes() == b"new" and path.stat().st_mode & 0o777 == 0o600


def test_a_fifo_at_the_results_file_is_refused_without_blocking(tmp_path):
    from activenav.errors import InputError
    from activenav.app.result_log import ResultLog

    os.mkfifo(tmp_path / "fbe-fixed.jsonl")
    with pytest.raises(InputError, match="is a link or not a regular file"):
        ResultLog(tmp_path / "fbe-fixed.jsonl").open({})


def test_a_failed_write_keeps_the_old_file_and_removes_the_temporary(tmp_path):
    path = tmp_path / "checkpoint.pt"
    path.write_bytes(b"old")
    with pytest.raises(RuntimeError):
        with atomic.replacing(path) as tmp:
            tmp.write_bytes(b"half")
            raise RuntimeError("killed mid-write")
    assert path.read_bytes() == b"old" and sorted(p.name for p in tmp_path.iterdir()) == ["checkpoint.pt"]


def test_append_refuses_a_link(tmp_path):
    outside = tmp_path / "outside.jsonl"
    outside.write_text("")
    (tmp_path / "results.jsonl").symlink_to(outside)
    with pytest.raises(OSError):
        atomic.open_append(tmp_path / "results.jsonl")
    fd = atomic.open_append(tmp_path / "fresh.jsonl")
    os.write(fd, b"{}\n")
    os.close(fd)
    assert (tmp_path / "fresh.jsonl").read_text() == "{}\n"


def test_eval_never_writes_outside_its_out_folder_through_planted_links(tmp_path, capsys):
    outside = tmp_path / "outside"
    outside.mkdir()
    victims = {name: outside / name for name in ("a.jsonl", "b.md", "c.json", "d.png")}
    for victim in victims.values():
        victim.write_text("precious")
    out = tmp_path / "out"
    out.mkdir()
    args = ["eval", "--planner", "oracle", "--camera", "fixed", "--episodes", "1", "--max-steps", "5",
            "--out", str(out)]
    (out / "oracle-fixed.jsonl").symlink_to(victims["a.jsonl"])
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "oracle-fixed.jsonl" in err and "is a link or not a regular file" in err
    (out / "oracle-fixed.jsonl").unlink()
    (out / "summary.md").symlink_to(victims["b.md"])
    (out / "summary.json").symlink_to(victims["c.json"])
    (out / "explored_area.png").symlink_to(victims["d.png"])
    assert main(args) == 0
    assert all(v.read_text() == "precious" for v in victims.values())
    assert not any(p.is_symlink() for p in out.iterdir())


@pytest.mark.parametrize("where", ["a file", "under a file", "in /proc"])
def test_results_folders_that_cannot_be_made_are_one_line(tmp_path, capsys, where):
    (tmp_path / "f").write_text("x")
    out = {"a file": tmp_path / "f", "under a file": tmp_path / "f" / "out", "in /proc": Path("/proc/activenav-out")}[where]
    assert main(["eval", "--planner", "oracle", "--camera", "fixed", "--episodes", "1", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith(f"activenav: error: {out}")


def test_a_fifo_as_scenes_is_refused_without_reading_it(tmp_path, capsys):
    fifo = tmp_path / "plans.txt"
    os.mkfifo(fifo)
    with pytest.raises(SystemExit) as exit_:  # an argument error: argparse exits
        main(["eval", "--scenes", str(fifo), "--episodes", "1", "--out", str(tmp_path / "o")])
    assert exit_.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "not a regular file or folder" in err
