#!/usr/bin/env bash
# The end-to-end rows of Tables D, C and A (issue 14) on the house benchmark's test split: the
# DD-PPO agent with the fixed camera, the naive camera, the separated EXPO camera and (when their
# models exist) 4 fixed cameras and the joint active camera, and the multion (ProjNeural) agent with
# the fixed, naive and separated cameras when its model exists and 4 fixed cameras and the joint
# one when their models exist (each paired with ddppo's row of the same camera), all paired with
# the modular rows of scripts/paper_tables.sh (the same episodes: same source, seed and budget).
# Each eval folder resumes; `activenav report` writes the paired tables.
#
# Usage: bash scripts/e2e_tables.sh [EPISODES] [OUT] [GOALS] [MODULAR]
#   EPISODES  episodes per cell (default 200)
#   OUT       folder of the eval runs (default runs/test-e2e)
#   GOALS     which m-ON, in order (default "1 2 3")
#   MODULAR   folder of paper_tables.sh's runs to pair with (default runs/test; skipped when absent)
#   NAV_FIXED (environment) the fixed-camera model (default the shipped activenav/data/ddppo_fixed.pt)
#   NAV_MULTI, NAV_JOINT (environment) the 4-fixed-camera and joint models (default the shipped
#             activenav/data/ddppo_multi_fixed.pt, ddppo_joint.pt; a row is skipped when its file is absent)
#   NAV_MULTION, NAV_MULTION_MULTI, NAV_MULTION_JOINT (environment) the multion fixed-camera,
#             4-fixed-camera and joint models (default the shipped activenav/data/multion_fixed.pt,
#             multion_multi_fixed.pt, multion_joint.pt; skipped when absent, the 4-camera and joint
#             rows also when the fixed model is: its rows are paired with that one's)
set -euo pipefail
n=${1:-200}
out=${2:-runs/test-e2e}
goals=${3:-1 2 3}
modular=${4:-runs/test}
model=${NAV_FIXED:-activenav/data/ddppo_fixed.pt}
cameras=(fixed naive separated)
models=(--nav-checkpoint "fixed=$model")
add_model() {  # CAMERAS MODELS SETTING PATH: the setting's row (into the two named arrays), when its model file exists
  local -n cams=$1 mods=$2
  if [ -f "$4" ]; then
    cams+=("$3")
    mods+=(--nav-checkpoint "$3=$4")
  fi
}
add_model cameras models multi-fixed "${NAV_MULTI:-activenav/data/ddppo_multi_fixed.pt}"
add_model cameras models joint "${NAV_JOINT:-activenav/data/ddppo_joint.pt}"
multion=${NAV_MULTION:-activenav/data/multion_fixed.pt}
multion_cameras=(fixed naive separated)
multion_models=(--nav-checkpoint "fixed=$multion")
add_model multion_cameras multion_models multi-fixed "${NAV_MULTION_MULTI:-activenav/data/multion_multi_fixed.pt}"
add_model multion_cameras multion_models joint "${NAV_MULTION_JOINT:-activenav/data/multion_joint.pt}"
workers=${ACTIVENAV_WORKERS:-2}

for m in $goals; do
  dir="$out/house-${m}on"
  activenav eval --scenes house:test --goals "$m" --episodes "$n" --workers "$workers" --compare \
    --planner ddppo --camera "${cameras[@]}" "${models[@]}" --out "$dir"
  if [ -f "$multion" ]; then
    activenav eval --scenes house:test --goals "$m" --episodes "$n" --workers "$workers" --compare \
      --planner multion --camera "${multion_cameras[@]}" "${multion_models[@]}" --out "$dir"
    activenav report "$dir" --against planner --reference-planner ddppo --out "$dir/paired_vs_ddppo.md"
  fi
  activenav report "$dir" --out "$dir/paired_camera.md"
  if [ -f "$modular/house-${m}on/fbe-fixed.jsonl" ]; then
    activenav report "$dir" "$modular/house-${m}on" --against planner --out "$dir/paired_vs_fbe.md"
  fi
done
