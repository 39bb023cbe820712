"""User-facing input errors. Each renders as one line naming the file and what is wrong; the CLI
prints `str(err)` and exits non-zero instead of showing a traceback."""

from pathlib import Path


class InputError(Exception):
    """Bad user input: a malformed file, an unknown option value, an out-of-range index."""

    def __init__(self, source: str | Path, problem: str):
        self.source = str(source)
        self.problem = problem
        super().__init__(f"{self.source}: {problem}")

    def __reduce__(self):  # raised in an eval or training worker, it must reach the parent intact
        return (self.__class__, (self.source, self.problem))


class SceneFormatError(InputError):
    """A plan, map or scene id that cannot be turned into a Scene."""


class EpisodeFormatError(InputError):
    """An episode dataset file that does not follow the schema."""


class CheckpointError(InputError):
    """A checkpoint that is missing, corrupt or for another model."""
