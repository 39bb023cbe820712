"""Navigation-policy factories by planner name (the CLI's --planner): each returns a
`NavPolicyFactory` that builds the policy of one episode."""

from __future__ import annotations

from dataclasses import replace
from functools import lru_cache
from pathlib import Path

from activenav.agent import EpisodeContext, EpisodeTruth, NavPolicyFactory
from activenav.errors import CheckpointError, InputError
from activenav.ground_truth import occupancy_on_grid
from planners.fbe import FrontierExplorer
from planners.oracle import OracleAgent, OracleConfig


def _truth_of(context: EpisodeContext, planner: str) -> EpisodeTruth:
    if context.truth is None:
        raise ValueError(f"the {planner} planner plans on the ground truth: the episode context has none")
    return context.truth


def oracle_factory() -> NavPolicyFactory:
    """The ground-truth agent: true occupancy and true goal positions, shortest paths."""

    def make(context, grid, rng):
        truth = _truth_of(context, "oracle")
        occupancy = occupancy_on_grid(truth.navgrid, grid, context.robot.body.radius_m)
        config = OracleConfig()
        config = replace(config, navigator=context.robot.navigator(config.navigator))
        return OracleAgent(occupancy, grid, {category: (x, y) for category, x, y in truth.goals}, rng, config)

    return make


def fbe_factory(unknown_weight: float = 1.0) -> NavPolicyFactory:
    """Mapping + frontier-based exploration on the mapper's maps (official target rule);
    `unknown_weight` as in `activenav.robot.RobotConfig.explorer`."""

    def make(context, grid, rng):
        return FrontierExplorer(rng, context.robot.explorer(unknown_weight), grid)

    return make


DEFAULT_OCCANT_CHECKPOINT = Path(__file__).resolve().parent / "data" / "occant.pt"
"""The shipped anticipation model (trained by `activenav train-occant`, log beside it)."""


def load_occant_checkpoint(path: Path = DEFAULT_OCCANT_CHECKPOINT):
    """The anticipation network episodes run (planners.anticipation.AnticipationNet, numpy) of the
    checkpoint in `path`; CheckpointError (one line) when missing, corrupt or another model's.
    Read without torch, so an evaluation process of the OccAnt planner does not import it; cached
    per file version (path, size, modification time), so a file rewritten in place is read again."""
    try:
        stat = Path(path).stat()
        version = (stat.st_size, stat.st_mtime_ns)
    except OSError:
        version = None  # the loader reports the missing file
    return _load_occant_version(Path(path), version)


@lru_cache(maxsize=4)
def _load_occant_version(path: Path, version):
    from activenav.io.checkpoint import read_checkpoint
    from planners.anticipation import CHECKPOINT_FORMAT, anticipation_from_payload

    payload = read_checkpoint(path, CHECKPOINT_FORMAT, "an OccAnt", without_torch=True)
    try:
        return anticipation_from_payload(payload)
    except ValueError as err:
        raise CheckpointError(path, str(err)) from None


def load_occant_model(path: str | Path):
    """The trainable anticipation model (planners.occant.OccAntModel, torch) of an OccAnt
    checkpoint file, read afresh (planners.occant's payload in activenav.io.checkpoint's file);
    CheckpointError (one line) when missing, corrupt or another model's."""
    from activenav.io.checkpoint import read_checkpoint
    from planners.anticipation import CHECKPOINT_FORMAT
    from planners.occant import occant_from_payload

    payload = read_checkpoint(path, CHECKPOINT_FORMAT, "an OccAnt")
    try:
        return occant_from_payload(payload)
    except ValueError as err:
        raise CheckpointError(path, str(err)) from None


def save_occant_model(path: str | Path, model, meta: dict | None = None) -> None:
    """Write the anticipation model (and `meta`) as the checkpoint `load_occant_model` reads, atomically."""
    from activenav.io.checkpoint import write_checkpoint
    from planners.anticipation import CHECKPOINT_FORMAT
    from planners.occant import occant_payload

    write_checkpoint(path, CHECKPOINT_FORMAT, occant_payload(model, meta))


def occant_factory(checkpoint: Path | None = None) -> NavPolicyFactory:
    """OccAnt-style: FBE on the depth map plus the confident predicted obstacles of the model in
    `checkpoint` (None: the shipped one)."""
    from planners.occant_nav import OccAntExplorer

    path = Path(checkpoint) if checkpoint is not None else DEFAULT_OCCANT_CHECKPOINT
    model = load_occant_checkpoint(path)

    def make(context, grid, rng):
        try:
            return OccAntExplorer(model, rng, grid, context.robot.sensor(), context.robot.explorer(),
                                  local=context.robot.local_map())
        except ValueError as err:  # a model made for another map geometry
            raise CheckpointError(path, str(err)) from None

    return make


def occant_gt_factory() -> NavPolicyFactory:
    """OccAnt with ground-truth anticipation (the paper's OccAnt rows): FBE on the depth map
    completed by the true occupancy grown from what the camera saw (planners.occant_gt)."""
    from planners.occant_gt import OccAntGTExplorer

    def make(context, grid, rng):
        truth = _truth_of(context, "occant-gt")
        return OccAntGTExplorer(occupancy_on_grid(truth.navgrid, grid, context.robot.body.radius_m), rng, grid,
                                context.robot.explorer())

    return make


def nav_policy_factory(planner: str, occant_checkpoint: Path | None = None) -> NavPolicyFactory:
    """The factory of `planner`; `occant_checkpoint` is the anticipation model of "occant"."""
    from activenav.registry import PLANNERS

    if planner not in PLANNERS:
        raise InputError("--planner", f"unknown planner {planner!r}; choose one of {', '.join(sorted(PLANNERS))}")
    maker = PLANNERS[planner].load()
    return maker(occant_checkpoint) if planner == "occant" else maker()
