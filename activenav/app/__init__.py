"""The edges of the house: the CLI and its commands (run, eval, report, train), the paired
report, the rerun viewer and figures. All printing and rerun live here, and the progress bars
but the OccAnt trainer's (activenav.learn, behind its `progress` flag)."""
