"""`activenav report RUN_DIR [RUN_DIR ...]`: the tables of eval results folders, read back.

- default (`--against camera|planner`): Table D and the paired differences of every method with
  the same planner's reference camera or the reference planner (activenav.app.paired), over the
  folders together (e.g. one per m-ON);
- `--against run`: each method of each folder after the first paired with the same method in the
  first (two models of one agent, evaluated apart);
- `--against trainings --reference-runs DIR ...`: each folder one training (seed) of a recipe
  (a training's folders of other m-ON: the same model files), the RUN_DIRs against the reference
  recipe's folders, with intervals over episodes and over trainings (activenav.app.trainings).
Every folder must hold runs of the same settings (source, seed, max_steps, split), so that episode
N is the same episode everywhere; a method and m-ON may appear once (per folder with run or
trainings).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from activenav.app.paired import by_method_and_m, paired_runs_table, paired_table
from activenav.app.report import BootstrapConfig, summarise, table_d
from activenav.app.result_log import read_records, source_key
from activenav.app.trainings import TRAININGS_FOOTNOTE, trainings_table
from activenav.errors import InputError
from activenav.io import atomic


def _read_folders(run_dirs: list[Path], per_folder: bool) -> list[tuple[Path, list[dict]]]:
    """[(folder, records)] of eval results folders run with one set of settings; InputError naming
    the folder or file otherwise. per_folder: a method and m-ON may repeat across folders."""
    resolved = [d.resolve() for d in run_dirs]
    for k, where in enumerate(resolved):
        if where in resolved[:k]:
            raise InputError(run_dirs[k], f"is {run_dirs[resolved.index(where)]} again: give each folder once")
    runs, owners, per_dir = {}, {}, []
    for run_dir in run_dirs:
        if not run_dir.is_dir():
            raise InputError(run_dir, "not a folder of eval results")
        files = sorted(run_dir.glob("*.jsonl"))
        if not files:
            raise InputError(run_dir, "holds no <planner>-<camera>.jsonl results of activenav eval")
        in_dir = []
        for path in files:
            found, _ = read_records(path)
            for record in found.values():
                run = dict(record.get("run") or {})
                goals = run.pop("goals", None)
                run.pop("checkpoint", None)  # kept by records older than "models": the methods still pair
                run["source"] = source_key(run.get("source"))
                runs.setdefault(json.dumps(run, sort_keys=True), path)
                key = (record["planner"], record["camera"], goals if goals is not None else record["num_goals"])
                owner = owners.setdefault((run_dir, *key) if per_folder else key, path)
                if owner != path:
                    raise InputError(path, f"{owner} holds {key[0]}+{key[1]} {key[2]}-ON results too: "
                                           "give each method and m-ON once")
            in_dir.extend(found.values())
        per_dir.append((run_dir, in_dir))
    if len(runs) > 1:
        first, second = list(runs.values())[:2]
        raise InputError(second, f"holds runs with other settings than {first}: paired differences need the "
                                 "same episodes")
    return per_dir


def _training(run_dir: Path, records: list[dict]) -> tuple[str, dict[int, dict[int, dict]], dict]:
    """(method, {m: {episode_index: record}}, model files by content) of one training's folder."""
    groups = by_method_and_m(records)
    methods = sorted({method for method, _ in groups})
    if len(methods) != 1:
        raise InputError(run_dir, f"holds {' and '.join(methods)}: a training's folder holds one method")
    models = {k: v for r in records for k, v in (r.get("models") or {}).items() if k.endswith("_sha256")}
    return methods[0], {m: episodes for (_, m), episodes in groups.items()}, models


def _repeated_training(owners: dict[int, Path], same_side: bool, by_m: dict, has_models: bool) -> Path | None:
    """The folder a new folder with the same model files as `owners` (the folders, per m-ON, that
    ran them before) repeats, or None where it may join them as one training: it may not run an
    m-ON they ran, stand on the other side of the comparison, or hold no model files at all (a
    planner with a rule camera: nothing would tell its trainings apart)."""
    if not owners:
        return None
    again = [owners[m] for m in by_m if m in owners]
    if again:
        return again[0]
    return None if same_side and has_models else next(iter(owners.values()))


def trainings_text(recipe: list[tuple[Path, list[dict]]], reference: list[tuple[Path, list[dict]]],
                   config: BootstrapConfig) -> str:
    """The tables of `activenav.app.trainings` per m-ON every training holds. Folders that ran the
    same model files on different m-ON (one per m-ON, as `eval --out .../house-Mon` writes them) are
    one training; the same model files twice on one m-ON, or on both sides, are refused."""
    sides = []
    seen: dict[str, tuple[int, dict[int, Path]]] = {}  # model files -> (side, {m: folder})
    for side, group in enumerate((recipe, reference)):
        trainings: dict[str, dict[int, tuple[str, dict]]] = {}
        method = None
        for run_dir, records in group:
            name, by_m, models = _training(run_dir, records)
            if method is not None and name != method:
                raise InputError(run_dir, f"holds {name}, the other trainings of its recipe {method}")
            method = name
            digest = json.dumps(models, sort_keys=True)
            owner_side, owners = seen.setdefault(digest, (side, {}))
            first = _repeated_training(owners, owner_side == side, by_m, bool(models))
            if first is not None:
                raise InputError(run_dir, f"ran the same model files as {first}: each training's folders must be "
                                          "another training's or hold other m-ON")
            owners.update({m: run_dir for m in by_m})
            trainings.setdefault(digest, {}).update({m: (str(run_dir), episodes) for m, episodes in by_m.items()})
        if len(trainings) < 2:
            raise InputError(group[0][0] if group else "--reference-runs",
                             "--against trainings compares recipes of two or more trainings each (one folder per "
                             "training and m-ON)")
        sides.append(list(trainings.values()))
    tables = []
    for m in sorted({m for trainings in sides for by_m in trainings for m in by_m}):
        if all(m in by_m for trainings in sides for by_m in trainings):
            try:
                tables.append(trainings_table(*([by_m[m] for by_m in trainings] for trainings in sides), m, config))
            except ValueError as err:
                raise InputError(recipe[0][0], str(err)) from None
    if not tables:
        raise InputError(recipe[0][0], "no m-ON is held by every training")
    return "\n\n".join(tables) + TRAININGS_FOOTNOTE


def report_command(args: argparse.Namespace) -> int:
    """The tables (module docstring), printed and written to --out (default RUN_DIR/paired_<against>.md)."""
    reference_runs = list(getattr(args, "reference_runs", None) or [])
    if reference_runs and args.against != "trainings":
        raise InputError("--reference-runs", "is the reference recipe of --against trainings")
    if args.against == "run" and len(args.run_dir) < 2:
        raise InputError("--against run", "pairs the first folder with the others: give two or more folders")
    if args.against == "trainings" and not reference_runs:
        raise InputError("--against trainings", "compares RUN_DIRs with --reference-runs: give both")
    per_folder = args.against in ("run", "trainings")
    per_dir = _read_folders(list(args.run_dir) + reference_runs, per_folder)
    config = BootstrapConfig(seed=args.seed)
    if args.against == "trainings":
        text = ("## A recipe against a reference recipe, over trainings\n\n"
                + trainings_text(per_dir[:len(args.run_dir)], per_dir[len(args.run_dir):], config))
    elif args.against == "run":
        try:
            table = paired_runs_table([(str(d), records) for d, records in per_dir], config)
        except ValueError as err:
            raise InputError(args.run_dir[1], str(err)) from None
        text = f"## Paired differences with the first folder\n\n{table}"
    else:
        records = [r for _, in_dir in per_dir for r in in_dir]
        paired = paired_table(records, args.against, args.reference_camera, args.reference_planner, config)
        text = f"## Table D\n\n{table_d(summarise(records, config))}\n\n## Paired differences\n\n{paired}"
    print(text)
    out = args.out if args.out is not None else args.run_dir[0] / f"paired_{args.against}.md"
    names = ", ".join(dict.fromkeys(d.name for d in [*args.run_dir, *reference_runs]))  # each name once
    atomic.write_text(out, f"# activenav report: {names}\n\n{text}\n")
    print(f"wrote {out}")
    return 0
