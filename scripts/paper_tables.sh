#!/usr/bin/env bash
# The paper's tables on held-out scenes (issue 9), from committed inputs:
#   Table D  (1/2/3-ON x {FBE, OccAnt-GT, OccAnt} x {fixed, naive, EXPO}) and Table B (FBE: 1 fixed
#   vs 4 fixed cameras vs EXPO) on the house benchmark's test split; Table E (the same cameras with
#   FBE on LIFULL test apartments and on willow). Each eval folder resumes, so an interrupted run
#   continues where it stopped; `activenav report` then writes the tables with paired intervals
#   (OUT/house_test_vs_fixed.md, OUT/house_test_vs_fbe.md, OUT/<source>/paired_camera.md). The
#   summary.md each eval writes into its folder covers only that eval's methods: the reports are
#   the tables. Figure 3 (explored area vs step, FBE x cameras): OUT/house-Mon/explored_area_fbe.png.
#
# Usage: bash scripts/paper_tables.sh CHECKPOINT [EPISODES] [OUT] [TABLES]
#   CHECKPOINT  the EXPO checkpoint chosen on val (never on test)
#   EPISODES    episodes per cell (default 200)
#   OUT         folder of the eval runs (default runs/test)
#   TABLES      which parts, in order (default "d3 d1 d2 e"): dM = Table D + B rows at M-ON, e = Table E
#   EXPO_CAMERA=expo-sample (environment) evaluates EXPO with sampled actions instead of the most likely one
set -euo pipefail
ck=${1:?usage: paper_tables.sh CHECKPOINT [EPISODES] [OUT] [TABLES]}
n=${2:-200}
out=${3:-runs/test}
parts=${4:-d3 d1 d2 e}
workers=${ACTIVENAV_WORKERS:-2}
expo=${EXPO_CAMERA:-expo}  # or expo-sample, when val chose sampled actions
common=(--episodes "$n" --checkpoint "$ck" --workers "$workers")

for part in $parts; do
  case $part in
    d[123])
      m=${part#d}
      dir="$out/house-${m}on"
      activenav eval --scenes house:test --goals "$m" "${common[@]}" --compare \
        --planner fbe --camera fixed naive "$expo" multi-fixed --out "$dir"
      cp "$dir/explored_area.png" "$dir/explored_area_fbe.png"  # Figure 3; the next eval rewrites explored_area.png
      activenav eval --scenes house:test --goals "$m" "${common[@]}" --compare \
        --planner occant-gt occant --camera fixed naive "$expo" --out "$dir"
      ;;
    e)
      shared=$("${PYTHON:-python}" -c "from activenav.sim.scenes import shared_root as s; print(s() or '')")
      if [ -d "$shared/scenes/lifull" ]; then
        activenav eval --scenes "$shared/scenes/lifull" --split test --goals 3 "${common[@]}" --compare \
          --planner fbe --camera fixed naive "$expo" multi-fixed --out "$out/lifull-test-3on"
      else echo "no LIFULL plans in the shared folder: Table E's apartments skipped" >&2; fi
      if [ -f "$shared/maps/willow/willow-full.yaml" ]; then
        activenav eval --scenes "$shared/maps/willow/willow-full.yaml" --goals 3 "${common[@]}" --compare \
          --planner fbe --camera fixed naive "$expo" multi-fixed --out "$out/willow-3on"
      else echo "no willow map in the shared folder: Table E's office skipped" >&2; fi
      ;;
    *) echo "unknown part $part (d1, d2, d3 or e)" >&2; exit 2 ;;
  esac
done

dirs=()
for m in 1 2 3; do [ -d "$out/house-${m}on" ] && dirs+=("$out/house-${m}on"); done
if [ ${#dirs[@]} -gt 0 ]; then
  activenav report "${dirs[@]}" --out "$out/house_test_vs_fixed.md"
  activenav report "${dirs[@]}" --against planner --reference-planner fbe --out "$out/house_test_vs_fbe.md"
fi
for d in "$out/lifull-test-3on" "$out/willow-3on"; do
  [ -d "$d" ] && activenav report "$d" --out "$d/paired_camera.md"
done
exit 0
