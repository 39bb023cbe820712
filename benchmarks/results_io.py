"""The one way benchmarks record their figures: JSON under benchmarks/results/, written atomically."""

import json
from pathlib import Path

from activenav.atomic import write_text


def write_json(path: Path, data) -> None:
    """Write `data` as indented JSON to `path` (temporary file, fsync, rename)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    write_text(path, json.dumps(data, indent=2) + "\n")
