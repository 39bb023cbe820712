"""`activenav` command line: argument parsing and error reporting only; each command's work lives
in its own module (activenav.app.run, activenav.app.evaluation, activenav.app.train).

Bad input of any kind (a malformed file, an unknown option, an index out of range) ends in one
line on stderr naming what is wrong and exit status 2, never a traceback.

Every option of every command is defined here, and a command's module is imported only when that
command runs: building the parser imports no torch, pybullet, scipy or numba, so `--help` and
argument errors answer at once (tests/test_cli.py checks the imports). Paths given to --scenes and
--dataset are checked here too, before any command module loads.
"""

import argparse
import logging
import math
import sys
import tempfile
from pathlib import Path

from activenav import registry
from activenav.app.checks import check_conflicts
from activenav.errors import InputError

DESCRIPTION = ("activenav: multi-object navigation with an active camera (mapping, frontier exploration, "
               "A*, the EXPO camera policy). Run one episode, evaluate methods on many, report paired "
               "differences, train the camera policy or the anticipation model.")

DEFAULT_RERUN_URL = "rerun+http://127.0.0.1:9876/proxy"
"""Where a rerun viewer listens by default (rerun's own default for --connect)."""

PLANNERS = (*registry.PLANNERS, *registry.END_TO_END_AGENTS)
CAMERAS = (*registry.CAMERAS, *(c for c in registry.END_TO_END_CAMERAS if c not in registry.CAMERAS))
SPLITS = ("train", "val", "test")


def _non_negative_int(text: str) -> int:
    value = int(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {value}")
    return value


def _positive_int(text: str) -> int:
    value = int(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {value}")
    return value


def _port(text: str) -> int:
    value = int(text)
    if not 1 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"must be a port number in 1..65535, got {value}")
    return value


def _non_negative_float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value) or value < 0:
        raise argparse.ArgumentTypeError(f"must be a finite number >= 0, got {text}")
    return value


def _positive_float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text}")
    return value


def _probability(text: str) -> float:
    value = float(text)
    if not 0.0 < value <= 1.0:
        raise argparse.ArgumentTypeError(f"must be a probability in (0, 1], got {text}")
    return value


def _output_file(text: str) -> Path:
    """A file to write: its folder must exist and be writable (nothing is created on the way)."""
    path = Path(text)
    folder = path.parent
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{path}: is a folder, not a file to write")
    if path.is_symlink():
        raise argparse.ArgumentTypeError(f"{path}: is a link; files are never written through one")
    if not folder.is_dir():
        raise argparse.ArgumentTypeError(f"{folder}: no such folder (create it first)")
    try:  # a file can be made there (permissions, read-only or virtual filesystems such as /proc)
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as err:
        raise argparse.ArgumentTypeError(f"{folder}: cannot write there ({err.strerror})") from None
    return path


def _existing_path(text: str) -> Path:
    path = Path(text)
    if not path.exists():
        raise argparse.ArgumentTypeError(f"{path}: no such file or folder")
    if not (path.is_file() or path.is_dir()):
        raise argparse.ArgumentTypeError(f"{path}: not a regular file or folder (a FIFO, device or socket)")
    return path


HOUSE_SOURCES = ("house:train", "house:val", "house:test")
"""--scenes values naming a split of the multi-room house benchmark (activenav.sim.scenes.house)."""


def _scenes_source(text: str) -> Path:
    """A --scenes value: one of HOUSE_SOURCES, or an existing file or folder."""
    return Path(text) if text in HOUSE_SOURCES else _existing_path(text)


def _add_scene_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scenes", type=_scenes_source, default=None,
                   help="house:train|val|test (the multi-room house benchmark), a LIFULL plan file or folder, or a "
                        "ROS map yaml or folder of them (default: embedded procedural houses)")
    p.add_argument("--dataset", type=_existing_path, default=None, help="episode dataset (.json.gz, MultiON schema)")
    p.add_argument("--goals", type=int, choices=(1, 2, 3), default=3, help="m of m-ON for generated episodes")
    p.add_argument("--seed", type=_non_negative_int, default=0, help="seed of episode generation and of the agent")
    p.add_argument("--max-steps", type=_positive_int, default=500, help="step budget per episode")


def _add_agent_args(p: argparse.ArgumentParser, planner_default: str, camera_default: str) -> None:
    p.add_argument("--planner", choices=PLANNERS, default=planner_default,
                   help=f"navigation planner ({registry.choices_help(registry.PLANNERS)}) or end-to-end agent "
                        f"({'; '.join(f'{k}: {v}' for k, v in registry.END_TO_END_AGENTS.items())})")
    p.add_argument("--camera", choices=CAMERAS, default=camera_default,
                   help=f"camera policy ({registry.choices_help(registry.CAMERAS)}); with an end-to-end agent: "
                        + "; ".join(f"{k}: {v}" for k, v in registry.END_TO_END_CAMERAS.items()))
    _add_model_args(p)


def _add_model_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--checkpoint", type=Path, default=None,
                   help="EXPO checkpoint (default: the one shipped in the package)")
    p.add_argument("--occant-checkpoint", type=Path, default=None,
                   help="anticipation model of --planner occant (default: the shipped one; train-occant "
                        "writes OUT/occant.pt)")
    p.add_argument("--nav-checkpoint", type=_camera_model, action="append", default=None, metavar="CAMERA=PATH",
                   help="model of an end-to-end --planner for one of its cameras, e.g. fixed=runs/nav/checkpoint.pt "
                        "(repeat for several; naive and separated run the fixed one; default: the shipped "
                        "activenav/data/<agent>_<camera>.pt, where one is shipped)")


def _camera_model(text: str) -> tuple[str, Path]:
    """A --nav-checkpoint value: CAMERA=PATH."""
    camera, sep, path = text.partition("=")
    if not sep or camera not in registry.END_TO_END_MODELS or not path:
        raise argparse.ArgumentTypeError(f"{text!r} is not CAMERA=PATH with CAMERA one of "
                                         f"{', '.join(registry.END_TO_END_MODELS)}")
    return camera, Path(path)


class _Parser(argparse.ArgumentParser):
    """argparse with the one-line error of the rest of the CLI (no usage block)."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="activenav", description=DESCRIPTION)
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress of the library")
    sub = parser.add_subparsers(dest="command", required=True)

    run = sub.add_parser("run", help="run one episode and print its metrics")
    run.add_argument("--episode", type=_non_negative_int, required=True, help="episode index in the dataset")
    _add_scene_args(run)
    _add_agent_args(run, planner_default="fbe", camera_default="expo")
    run.add_argument("--viz", action="store_true", help="spawn the rerun viewer (needs a display)")
    run.add_argument("--connect", nargs="?", const=DEFAULT_RERUN_URL, default=None, metavar="URL",
                     help="stream to a rerun viewer already running, here or on another machine "
                          f"(rerun's --connect; default URL {DEFAULT_RERUN_URL})")
    run.add_argument("--stdout", action="store_true",
                     help="stream the recording to standard output (rerun's --stdout: pipe it into `rerun -` or a "
                          ".rrd file); the episode's text goes to stderr")
    run.add_argument("--serve", action="store_true",
                     help="host the recording and rerun's web viewer in this process (rerun's --serve; ports 9876 "
                          "and 9090, or --serve-ports), print the viewer's URL and keep serving after the episode "
                          "until Ctrl-C")
    run.add_argument("--serve-ports", type=_port, nargs=2, metavar=("GRPC", "WEB"), default=None,
                     help="the gRPC and web viewer ports --serve hosts on (default 9876 9090, rerun's), e.g. to "
                          "serve two episodes at once")
    run.add_argument("--save", type=_output_file, default=None, help="write the rerun recording to this .rrd file")
    run.add_argument("--snapshot", type=_output_file, default=None,
                     help="draw the last step's view (map, crop, RGB, depth) with matplotlib to this PNG")

    ev = sub.add_parser("eval", help="evaluate methods on many episodes: JSONL, tables with 95%% intervals, figures")
    _add_scene_args(ev)
    ev.add_argument("--split", choices=SPLITS, default=None, help="keep only the LIFULL plans of this split (with house:<split>, must name the same split)")
    ev.add_argument("--episodes", type=_positive_int, default=None,
                    help="first N episodes of the source (default: all of --dataset, else 50 generated)")
    ev.add_argument("--planner", nargs="+", choices=PLANNERS, default=["fbe"],
                    help="navigation planner(s), as for `run`")
    ev.add_argument("--camera", nargs="+", choices=CAMERAS, default=["expo"], help="camera policy(ies), as for `run`")
    ev.add_argument("--compare", action="store_true",
                    help="run every planner x camera combination on the same episodes (Table D layout)")
    _add_model_args(ev)
    ev.add_argument("--workers", type=_positive_int, default=None,
                    help="worker processes (default 1); with --ray, actors (default one per CPU of the cluster)")
    ev.add_argument("--ray", nargs="?", const="local", default=None, metavar="ADDRESS",
                    help="run the episodes on Ray actors: a local Ray instance, or the cluster at ADDRESS "
                         "(what ray.init takes: auto, ray://head:10001); needs pip install 'activenav[ray]'")
    ev.add_argument("--out", type=Path, default=Path("eval-results"),
                    help="folder of the JSONL results, summary.md/.json and figures (reruns resume)")

    rp = sub.add_parser("report", help="Table D and paired differences of eval runs (same episodes, 95%% intervals; "
                                       "--against run: the paired differences only; --against trainings: two "
                                       "recipes over several trainings each)")
    rp.add_argument("run_dir", type=Path, nargs="+",
                    help="eval --out folder(s) (their <planner>-<camera>.jsonl files), e.g. one per m-ON; with "
                         "--against trainings one per training of the recipe compared")
    rp.add_argument("--against", choices=("camera", "planner", "run", "trainings"), default="camera",
                    help="compare each method with the same planner's reference camera, the reference planner, "
                         "(run) the same method in the first RUN_DIR, e.g. two models of one agent, or "
                         "(trainings) the RUN_DIRs' recipe with --reference-runs', intervals over episodes and trainings")
    rp.add_argument("--reference-runs", type=Path, nargs="+", default=None, metavar="DIR",
                    help="with --against trainings: the reference recipe's folders, one per training")
    rp.add_argument("--reference-camera", choices=CAMERAS, default="fixed", help="camera compared against")
    rp.add_argument("--reference-planner", choices=PLANNERS, default="fbe", help="planner compared against")
    rp.add_argument("--seed", type=_non_negative_int, default=0, help="seed of the bootstrap resampling")
    rp.add_argument("--out", type=_output_file, default=None,
                    help="markdown file of the tables (default: FIRST_RUN_DIR/paired_<against>.md)")

    tc = sub.add_parser("train-camera", help="train the EXPO camera policy with PPO (FBE navigator, resumable)")
    _add_ppo_run_args(tc, 2_000_000)
    tc.add_argument("--heading-weight", type=_non_negative_float, default=10.0,
                    help="reward per radian the camera turns toward the heuristic point (paper: 10)")
    tc.add_argument("--turn-weight", type=_non_negative_float, default=1.0,
                    help="penalty when the camera moves relative to the body (paper: 1)")
    tc.add_argument("--goal-weight", type=_non_negative_float, default=0.0,
                    help="bonus per episode goal the camera sees for the first time (not in the paper: 0)")
    tc.add_argument("--collision-weight", type=_non_negative_float, default=0.0,
                    help="penalty per step whose body motion collided (not in the paper: 0)")
    tc.add_argument("--progress-weight", type=_non_negative_float, default=0.0,
                    help="reward per metre of geodesic progress to the current goal (not in the paper: 0)")
    tc.add_argument("--path-area-weight", type=_non_negative_float, default=0.0,
                    help="reward per m^2 newly explored within 1 m of the next 3 m of the planned path (not in the paper: 0)")
    tc.add_argument("--versus-rule", action="store_true",
                    help="pay the area, heading and goal terms as the difference to the view the look-ahead rule's "
                         "action would have given this step (needs --action-frame lookahead; not in the paper)")
    tc.add_argument("--action-frame", choices=tuple(registry.ACTION_FRAMES), default="world",
                    help="what the policy's three camera actions are relative to: "
                         + "; ".join(f"{k}: {v}" for k, v in registry.ACTION_FRAMES.items()) + " (default: world)")
    tc.add_argument("--ray", nargs="?", const="local", default=None, metavar="ADDRESS",
                    help="put the --workers env workers on Ray actors: a local Ray instance, or the cluster at "
                         "ADDRESS (as for eval); the same envs and results; needs pip install 'activenav[ray]'")

    tn = sub.add_parser("train-nav", help="train an end-to-end navigation agent with PPO (no planner; resumable)")
    _add_ppo_run_args(tn, 2_000_000)
    tn.add_argument("--agent", choices=tuple(registry.END_TO_END_AGENTS), default="ddppo",
                    help="ddppo: the DD-PPO no-map agent (depth + goal mask -> CNN, goal and previous-action "
                         "embeddings, GRU); multion: the same with a map of projected image features (ProjNeural; "
                         "with multi-fixed, of all four views)")
    tn.add_argument("--camera", choices=registry.END_TO_END_MODELS, default="fixed",
                    help="fixed: MultiON's 4 actions, camera fixed to the body; multi-fixed: the same with front, left, "
                         "right and back views; joint: the official code's 10 body x camera actions")
    tn.add_argument("--num-goals", type=_positive_int, default=3, help="goals per training episode (default 3)")
    tn.add_argument("--entropy-coef", type=_non_negative_float, default=0.01, help="entropy bonus weight (MultiON: 0.01)")
    tn.add_argument("--init-from", type=_existing_path, default=None, metavar="FIXED_MODEL",
                    help="with --camera joint or fixed: start the network as this fixed-camera model of --agent "
                         "(joint: its actions mapped as the official code does, the camera variants less likely; "
                         "fixed: trained on, reading the inputs --random-pan / --camera-inputs add, unread at "
                         "first; default: a fresh network)")
    tn.add_argument("--camera-variant-drop", type=_non_negative_float, default=None, metavar="NATS",
                    help="with --init-from: how far below its body motion's logit each camera variant starts "
                         "(default 3: the two variants take ~9%% of the motion's probability)")
    tn.add_argument("--random-pan", type=_probability, default=None, metavar="P",
                    help="with --camera fixed: pan the camera one step at random with probability P per step (back "
                         "toward the body otherwise) and observe its offset: a fixed model for --init-from that has "
                         "seen off-body views")
    tn.add_argument("--camera-inputs", action="store_true",
                    help="the network reads the camera policy's inputs too (EXPO's map crop and heuristic "
                         "direction, from a mapper of the episode), as the paper's joint agent (with --camera fixed: "
                         "its control, which sees the same without the free camera)")
    tn.add_argument("--area-reward", type=_non_negative_float, default=None, metavar="PER_M2",
                    help="add EXPO's area term to MultiON's reward: PER_M2 per m^2 a step's frame newly explores "
                         "on a mapper of the episode (default: none)")

    to = sub.add_parser("train-occant", help="train the OccAnt-style anticipation model on simulator ground truth")
    _add_train_occant_args(to)
    return parser


def _add_ppo_run_args(p: argparse.ArgumentParser, total_steps: int) -> None:
    """The options train-camera and train-nav share: the run folder, the PPO budget and schedule, the scenes."""
    p.add_argument("--out", type=Path, required=True, help="run folder: checkpoint.pt, metrics.jsonl, run.json")
    p.add_argument("--total-steps", type=_positive_int, default=total_steps, help="env steps of the whole run")
    p.add_argument("--num-envs", type=_positive_int, default=16, help="parallel environments (default 16)")
    p.add_argument("--workers", type=_positive_int, default=None,
                   help="worker processes the envs are spread over, one per core (default: 2, or --num-envs if "
                        "fewer); the results do not depend on it")
    p.add_argument("--scenes", type=_existing_path, default=None,
                   help="LIFULL plan file or folder (only its train split is used; default: the shared LIFULL folder)")
    p.add_argument("--procedural", type=_non_negative_int, default=200, help="procedural training houses")
    p.add_argument("--houses", type=_non_negative_int, default=0,
                   help="multi-room houses of the benchmark's train split (house:0 ... house:N-1)")
    p.add_argument("--seed", type=_non_negative_int, default=1, help="seed of the whole run")
    p.add_argument("--max-steps", type=_positive_int, default=500, help="step budget per training episode")
    p.add_argument("--learning-rate", type=_positive_float, default=2.5e-4,
                   help="Adam learning rate at the first update (paper: 2.5e-4)")
    p.add_argument("--constant-lr", action="store_true",
                   help="keep the learning rate constant instead of annealing it linearly to 0 (official code anneals)")
    p.add_argument("--checkpoint-every", type=_positive_int, default=10, help="write the checkpoint every N updates")
    p.add_argument("--resume", action="store_true", help="continue the run in --out exactly where it stopped")


def _add_train_occant_args(p: argparse.ArgumentParser) -> None:
    """The options of `train-occant`, turned into a TrainConfig by
    activenav.app.train.occant_config_from_args. Their defaults are TrainConfig's, written out here
    so that building the parser does not import torch (tests/test_cli.py checks they agree)."""
    p.add_argument("--out", type=Path, default=Path("runs/occant"), help="folder of checkpoints and the training log")
    p.add_argument("--data-dir", type=Path, default=None, help="folder of the npz shards (default: OUT/data)")
    p.add_argument("--house-scenes", type=int, default=150, help="multi-room houses (benchmark train split) in the training split")
    p.add_argument("--procedural-scenes", type=int, default=0, help="procedural houses in the training split")
    p.add_argument("--lifull-scenes", type=int, default=350, help="LIFULL train-split plans in the training split")
    p.add_argument("--samples-per-scene", type=int, default=24, help="frames per scene")
    p.add_argument("--epochs", type=int, default=5, help="passes over the training samples")
    p.add_argument("--batch-size", type=int, default=96, help="samples per optimizer step")
    p.add_argument("--lr", type=float, default=2e-3, help="initial Adam learning rate (cosine decay)")
    p.add_argument("--seed", type=_non_negative_int, default=0, help="seed of data, initialisation and batches")
    p.add_argument("--resume", action="store_true", help="continue from OUT/checkpoint.pt")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bars")


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    try:
        check_conflicts(args)  # activenav.app.checks
        if args.command == "run":
            from activenav.app.run import run_command

            return run_command(args)
        if args.command == "eval":
            from activenav.app.evaluation import eval_command

            return eval_command(args)
        if args.command == "report":
            from activenav.app.report_command import report_command

            return report_command(args)
        if args.command == "train-camera":
            from activenav.app.train import train_camera_command

            return train_camera_command(args)
        if args.command == "train-nav":
            from activenav.app.train import train_nav_command

            return train_nav_command(args)
        if args.command == "train-occant":
            from activenav.app.train import occant_config_from_args, progress_bar
            from activenav.learn.occant_data import untracked
            from activenav.learn.occant_train import train

            result = train(occant_config_from_args(args), untracked if args.no_progress else progress_bar)
            print(f"wrote {result.model_path}")
            return 0
    except InputError as err:
        print(f"activenav: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("activenav: interrupted", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
