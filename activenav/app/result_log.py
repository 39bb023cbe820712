"""The append-only JSONL of one method's eval results (`activenav eval --out DIR`, one file per
planner x camera): written one whole line per finished episode, read back with a torn last line
cut off, refused when its records were run with other settings or other model files."""

from __future__ import annotations

import json
import logging
import os
from pathlib import Path

from activenav.errors import InputError
from activenav.io import atomic

log = logging.getLogger(__name__)


def same_run(record: dict, run_config: dict, checkpoint: str | None = None) -> bool:
    """Whether `record` was run with the settings `run_config` (ResultLog.open: a record written
    before models were kept by content names the --checkpoint it ran with in its settings)."""
    run = dict(record.get("run") or {})
    legacy = run.pop("checkpoint", None)
    if source_key(run.get("source")) != source_key(run_config.get("source")):
        return False
    run.pop("source", None)
    if run != {k: v for k, v in run_config.items() if k != "source"}:
        return False
    return "models" in record or legacy == checkpoint


def source_key(source):
    """The scene source of a run's settings as compared: an existing file or folder by its resolved
    path (../shared/... and /work/shared/... are one source; a relative path resolves against the
    current folder), anything else (house:test, procedural) as written."""
    if not isinstance(source, str) or not source:
        return source
    path = Path(source)
    try:
        return str(path.resolve()) if path.exists() else source
    except OSError:
        return source


def _contents(models: dict) -> dict:
    """The model files of a record by content (their SHA-256), not by the path they were given as:
    the shipped file named explicitly or by default, or a copy of it, runs the same episodes."""
    return {key: value for key, value in models.items() if key.endswith("_sha256")}


class ResultLog:
    """The append-only JSONL of one method (module docstring)."""

    def __init__(self, path: Path):
        self.path = Path(path)
        self._fd: int | None = None

    def open(self, run_config: dict, models: dict | None = None, checkpoint: str | None = None) -> dict[int, dict]:
        """Open for appending (a link or a non-regular file at the path is refused before anything
        is read), read the finished episodes {index: record}, cut off a torn last line. Records of
        other settings, or of other model files (`models`), are refused. The settings say which
        episodes ran (the same for every method, so that methods pair); the model files are
        told apart by content. Records from before models were kept carry --checkpoint in their
        settings instead: they must name `checkpoint`."""
        if self.path.is_symlink() or (self.path.exists() and not self.path.is_file()):
            raise InputError(self.path, "is a link or not a regular file; results are never written through one")
        try:
            fd = atomic.open_append(self.path)
        except OSError as err:
            raise InputError(self.path, f"cannot append results ({err.strerror})") from None
        try:
            records, torn = read_records(self.path)
            for record in records.values():
                if not same_run(record, run_config, checkpoint):
                    raise InputError(self.path, f"holds episodes run with other settings ({record.get('run')} vs "
                                                f"{run_config}); use another --out or delete the file")
                if models is not None and _contents(record.get("models", models)) != _contents(models):
                    raise InputError(self.path, f"holds episodes of other model files ({record['models']} vs "
                                                f"{models}); use another --out or delete the file")
            if torn:
                log.warning("%s: ignoring a torn last line (%d bytes) left by an interrupted run", self.path, torn)
                os.ftruncate(fd, os.fstat(fd).st_size - torn)
        except BaseException:
            os.close(fd)
            raise
        self._fd = fd
        return records

    def append(self, record: dict) -> None:
        line = (json.dumps(record, separators=(",", ":")) + "\n").encode()
        written = os.write(self._fd, line)
        if written != len(line):
            raise OSError(f"{self.path}: short write ({written} of {len(line)} bytes)")
        os.fsync(self._fd)

    def close(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None


RECORD_KEYS = ("episode_index", "planner", "camera", "num_goals", "success", "progress", "spl", "ppl", "steps",
               "walked_m", "collisions", "max_steps", "found_steps", "explored_curve_m2")
"""Fields every result record has (record_from_result)."""


def read_records(path: Path) -> tuple[dict[int, dict], int]:
    """({episode_index: record} of a results JSONL (the first record of an index wins), length in
    bytes of a torn last line (0 if none)); InputError naming the line that is not a record."""
    records: dict[int, dict] = {}
    if not path.exists():
        return records, 0
    *lines, tail = path.read_bytes().split(b"\n")
    for number, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        try:
            record = json.loads(line)
            missing = [k for k in RECORD_KEYS if k not in record]
            index = int(record["episode_index"])
        except (ValueError, KeyError, TypeError):
            missing = ["a JSON object"]
        if missing:
            raise InputError(path, f"line {number} is not a result record (no {missing[0]}); remove it or use "
                                   "another --out")
        records.setdefault(index, record)
    return records, len(tail)


def other_methods(folder: Path, methods: set[tuple[str, str]], run_config: dict, indices,
                  checkpoint: str | None = None) -> list[dict]:
    """Records of the folder's result files of methods other than `methods` (planner, camera), run
    with the settings `run_config`, at the episode `indices` (the summary of an eval covers the
    folder's methods, not only the call's). A file that is not results, of other settings, or of a
    method already covered is left out with a warning."""
    wanted, covered, found = set(indices), set(methods), []
    own = {f"{planner}-{camera}.jsonl" for planner, camera in methods}
    for path in sorted(folder.glob("*.jsonl")):
        if path.name in own or not path.is_file():
            continue
        try:
            records, _ = read_records(path)
        except (InputError, OSError) as err:
            log.warning("left out of the summary: %s", err)
            continue
        kept = [r for i, r in sorted(records.items()) if i in wanted and same_run(r, run_config, checkpoint)]
        names = {(r["planner"], r["camera"]) for r in kept}
        if len(kept) < len([i for i in records if i in wanted]):
            log.warning("left out of the summary: %s holds records of other settings", path)
        if names & covered or len(names) > 1:
            log.warning("left out of the summary: %s holds a method already covered or several", path)
            continue
        covered |= names
        found += kept
    return found
