"""The camera policy's reward (DESIGN.md section 4; EXPO paper, weights from its official code).

    r = dA + lambda_he * (|theta_before| - |theta_after|) - lambda_turn * [camera moved vs body]

- dA: area newly explored during the step, m^2 (the mapper's explored area after minus before).
- theta: angle between the camera heading and the heuristic direction chosen at this step, before
  and after the step (`heuristic.angle_in_camera_frame` for both, so a candidate point is measured
  by its bearing from the agent's position at each time), radians; reward for turning toward it.
- the turn penalty is paid when the camera's offset from the body changed, i.e. the camera did not
  simply turn with the body (a fixed camera never pays it).

Four terms that are not in the paper, 0 by default (the paper's reward), added because on
multi-room houses the paper's terms do not tell a good camera from a bad one (docs/results.md,
"Why EXPO loses"): explored area per episode hardly differs between cameras, and the heading term
is maximised by the rule-based heuristic camera, which navigates worse than a fixed camera:
- goal: `goal_weight` per goal of the episode the camera sees for the first time (a pixel of its
  category in the semantic image), the information that ends MultiON episodes sooner;
- collision: -`collision_weight` when the body bumped into something this step;
- progress: `progress_weight` x the metres of geodesic distance to the current goal the body
  gained this step (MultiON's navigation reward; for a step that found its goal, the distance it
  had left). The camera does not drive, but what it shows decides where the planner drives: this
  term pays a camera for navigation that works, which area and heading do not measure. Training
  uses the simulator's ground-truth geodesics for it; nothing at evaluation reads them.

- path area: `path_area_weight` x the floor (m^2) newly explored during the step within
  `path_radius_m` of the next `path_ahead_m` of the path the navigation policy follows: what the
  camera shows of where the body is about to go. Unlike progress, which a camera action changes
  only steps later, this term pays the step that looked (the paper's coordination argument: a
  camera that reveals the route lets the planner re-plan early).

Versus the rule (`versus_rule`, not in the paper; only for a learner acting relative to the
look-ahead rule, `TrainEnvConfig.action_frame` "lookahead"): the terms a camera action changes at
once — area, heading and goal — are paid as the difference between the view the executed action
gave and the view the rule's own action would have given from the same body pose after the step
(rendered, and measured against the map before the executed view is registered, changing
nothing; no look-ahead guard), so that keeping the rule earns 0 on
them and leaving it earns exactly what leaving it revealed more (or less) this step. A one-step
counterfactual advantage over the rule: where the rule is best, every departure costs; where it
is not, the signal is not buried under the area every camera gains by walking. The turn penalty,
collision and progress terms stay as they are.

The terms are returned separately, each already weighted, so that logs can show them apart; the
reward is their sum.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from mapping.grid import wrap_angle


@dataclass(frozen=True)
class RewardConfig:
    heading_weight: float = 10.0
    """lambda_he: weight of the decrease of |theta| (per radian); official code 10."""
    turn_weight: float = 1.0
    """lambda_turn: penalty when the camera moved relative to the body; official code 1."""
    offset_tolerance_rad: float = 1e-6
    """Offset changes smaller than this do not count as a camera move (float noise)."""
    goal_weight: float = 0.0
    """Bonus per episode goal seen for the first time (module docstring); 0 in the paper."""
    collision_weight: float = 0.0
    """Penalty of a step whose body motion collided; 0 in the paper."""
    progress_weight: float = 0.0
    """Reward per metre of geodesic progress toward the current goal (module docstring); 0 in the paper."""
    path_area_weight: float = 0.0
    """Reward per m^2 newly explored near the path ahead (module docstring); 0 in the paper."""
    versus_rule: bool = False
    """Pay area, heading and goal relative to the look-ahead rule's view (module docstring)."""
    path_ahead_m: float = 3.0
    """Length of the path ahead of the body whose neighbourhood the path-area term counts."""
    path_radius_m: float = 1.0
    """Radius of that neighbourhood around the path's cells."""

    def __post_init__(self):
        if self.versus_rule and self.path_area_weight:
            raise ValueError("versus_rule does not pay the path-area term relative to the rule: set path_area_weight 0")
        for name in ("path_ahead_m", "path_radius_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {value}")


@dataclass(frozen=True)
class RewardTerms:
    area: float
    """dA, m^2."""
    heading: float
    """lambda_he * (|theta_before| - |theta_after|)."""
    turn: float
    """-lambda_turn when the camera moved relative to the body, else 0 (a non-positive number)."""
    goal: float = 0.0
    """goal_weight x the goals seen for the first time this step."""
    collision: float = 0.0
    """-collision_weight when the step collided, else 0."""
    progress: float = 0.0
    """progress_weight x the geodesic metres gained toward the current goal (negative when lost)."""
    path_area: float = 0.0
    """path_area_weight x the m^2 newly explored near the path ahead."""

    @property
    def total(self) -> float:
        return sum(self.as_dict().values())

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


def camera_moved_relative_to_body(
    body_yaw_before_rad: float, camera_yaw_before_rad: float, body_yaw_after_rad: float, camera_yaw_after_rad: float,
    tolerance_rad: float = 1e-6,
) -> bool:
    """Whether the camera-to-body offset changed over the step."""
    before = camera_yaw_before_rad - body_yaw_before_rad
    after = camera_yaw_after_rad - body_yaw_after_rad
    return abs(wrap_angle(after - before)) > tolerance_rad


def camera_reward(
    explored_before_m2: float,
    explored_after_m2: float,
    theta_before_rad: float,
    theta_after_rad: float,
    camera_moved: bool,
    config: RewardConfig = RewardConfig(),
    new_goals_seen: int = 0,
    collided: bool = False,
    progress_m: float = 0.0,
    path_area_m2: float = 0.0,
) -> RewardTerms:
    """The reward terms of one step (module docstring)."""
    heading = config.heading_weight * (abs(wrap_angle(theta_before_rad)) - abs(wrap_angle(theta_after_rad)))
    return RewardTerms(
        area=float(explored_after_m2 - explored_before_m2),
        heading=float(heading),
        turn=-float(config.turn_weight) if camera_moved else 0.0,
        goal=float(config.goal_weight) * new_goals_seen,
        collision=-float(config.collision_weight) if collided else 0.0,
        progress=float(config.progress_weight) * float(progress_m),
        path_area=float(config.path_area_weight) * float(path_area_m2),
    )
