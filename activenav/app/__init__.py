"""The edges of the house: the CLI and its commands (run, eval, report, train), the paired
report, the rerun viewer and figures. All printing, progress bars and rerun live here."""
