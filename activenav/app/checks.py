"""The CLI's checks of option combinations, after parsing: options that would be silently ignored
are refused with one line, worker counts capped to the machine (activenav.app.cli calls
`check_conflicts` before any command runs)."""

from __future__ import annotations

import argparse
import os
import sys

from activenav import registry
from activenav.errors import InputError


def check_conflicts(args: argparse.Namespace) -> None:
    """Options that would be silently ignored are refused instead; too many workers are capped."""
    if getattr(args, "dataset", None) is not None and getattr(args, "scenes", None) is not None:
        raise InputError("--scenes", "a --dataset names its own scenes: give one of --scenes and --dataset")
    cameras = args.camera if isinstance(getattr(args, "camera", None), list) else [getattr(args, "camera", None)]
    if getattr(args, "checkpoint", None) is not None and not any(c in ("expo", "expo-sample", "separated") for c in cameras):
        raise InputError("--checkpoint", "is an EXPO checkpoint, but no --camera expo, expo-sample or separated is "
                                         "asked for")
    planners = args.planner if isinstance(getattr(args, "planner", None), list) else [getattr(args, "planner", None)]
    if getattr(args, "occant_checkpoint", None) is not None and "occant" not in planners:
        raise InputError("--occant-checkpoint", "is an anticipation model, but no --planner occant is asked for")
    if args.command in ("run", "eval"):
        _check_end_to_end(args, planners, cameras)
    if args.command == "run" and args.stdout and (args.viz or args.save is not None or args.connect is not None):
        raise InputError("--stdout", "takes the whole recording: give it without --viz, --save or --connect")
    if args.command == "run" and args.serve and (args.viz or args.save is not None or args.connect is not None
                                                 or args.stdout):
        raise InputError("--serve", "keeps the recording for its web viewer: give it without --viz, --save, "
                                    "--connect or --stdout")
    if args.command == "run" and args.serve_ports is not None:
        if not args.serve:
            raise InputError("--serve-ports", "are the ports of --serve: give it with --serve")
        if args.serve_ports[0] == args.serve_ports[1]:
            raise InputError("--serve-ports", f"the gRPC and web viewer ports must differ, got {args.serve_ports[0]} twice")
    if args.command == "eval" and args.ray is None and args.workers is not None:
        cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
        if args.workers > cores:
            print(f"activenav: note: --workers {args.workers} capped to this machine's {cores} cores", file=sys.stderr)
            args.workers = cores
        available_mib = _available_memory_mib()
        fits = max(1, int(available_mib // WORKER_MEMORY_MIB)) if available_mib is not None else args.workers
        if args.workers > fits:
            print(f"activenav: note: --workers {args.workers} capped to {fits}: {available_mib:.0f} MiB of memory "
                  f"available, about {WORKER_MEMORY_MIB} MiB per worker", file=sys.stderr)
            args.workers = fits


def _check_end_to_end(args: argparse.Namespace, planners: list, cameras: list) -> None:
    """End-to-end agents take their own cameras and models; modular planners not theirs. Turns
    --nav-checkpoint into a dict camera -> path."""
    agents = [p for p in planners if p in registry.END_TO_END_AGENTS]
    modular = [p for p in planners if p not in registry.END_TO_END_AGENTS]
    for camera in cameras:
        if agents and camera not in registry.END_TO_END_CAMERAS:
            raise InputError("--camera", f"{camera} is not a camera of the end-to-end agent {agents[0]} "
                                         f"({', '.join(registry.END_TO_END_CAMERAS)})")
        if modular and camera not in registry.CAMERAS:
            raise InputError("--camera", f"{camera} is a camera of the end-to-end agents, not of the planner {modular[0]}")
    models = dict(args.nav_checkpoint or ())
    if len(models) != len(args.nav_checkpoint or ()):
        raise InputError("--nav-checkpoint", "names a camera twice")
    if models and not agents:
        raise InputError("--nav-checkpoint", "is a model of an end-to-end agent, but no such --planner is asked for")
    if models:
        from activenav.endtoend.actions import model_setting

        unused = sorted(set(models) - {model_setting(c) for c in cameras})
        if unused:
            raise InputError("--nav-checkpoint", f"{unused[0]}= is a model no --camera value asked for runs")
    args.nav_checkpoint = models


WORKER_MEMORY_MIB = 400
"""Memory an eval worker may need at its peak (measured 275-332 MB, docs/results.md "Speed issue"),
with a margin: more workers than the available memory holds are capped."""


def _available_memory_mib() -> float | None:
    """MemAvailable of /proc/meminfo in MiB; None where there is none (not Linux)."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) / 1024
    except (OSError, ValueError, IndexError):
        return None
    return None
