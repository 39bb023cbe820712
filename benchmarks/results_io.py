"""The one way benchmarks record their figures: JSON / markdown under benchmarks/results/, written
atomically, and only when ACTIVENAV_RECORD=1 — a recorded result is a deliberate act (committed
with the command that made it), not a side effect of every `pytest benchmarks` run, which would
leave the checkout dirty."""

import json
import os
from pathlib import Path

from activenav.io.atomic import write_text

RECORDING = os.environ.get("ACTIVENAV_RECORD") == "1"


def record_text(path: Path, text: str) -> None:
    """Write `text` to `path` when recording; otherwise say where it would have gone."""
    if not RECORDING:
        print(f"\n(not recorded: ACTIVENAV_RECORD=1 writes {path.name})")
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    write_text(path, text)


def write_json(path: Path, data) -> None:
    """Record `data` as indented JSON at `path` (record_text)."""
    record_text(path, json.dumps(data, indent=2) + "\n")
