#!/usr/bin/env bash
# Regenerates the figures in docs/ that do not need an eval run, from committed inputs:
#   docs/run_view.png            the README's view of an episode (activenav run --snapshot)
#   docs/viewer.png              the same episode in rerun's web viewer (--serve; needs chromium)
#   docs/expo_training.png       the shipped EXPO's training curves (activenav/data/expo_fbe_train_log.jsonl)
#   docs/training_*-300k.png     the controlled reward retrain (checkpoints/ablation/*-300k.metrics.jsonl)
#   docs/training_2m.png         the 2 M-step run (checkpoints/expo_2m/metrics.jsonl)
# The eval figures (explored area vs step, oracle budget) are written by `activenav eval --out`
# beside its results; docs/results.md gives the command of each.
set -euo pipefail
py=${PYTHON:-python}
activenav run --episode 0 --planner fbe --camera heuristic --max-steps 110 --snapshot docs/run_view.png
if command -v chromium >/dev/null || command -v chromium-browser >/dev/null || command -v google-chrome >/dev/null; then
  "$py" scripts/viewer_screenshot.py --out docs/viewer.png
else
  echo "make_figures: no chromium: docs/viewer.png not regenerated" >&2
fi
"$py" -m activenav.app.plot_training activenav/data/expo_fbe_train_log.jsonl docs/expo_training.png
for name in paper revised progress nav5; do
  f=checkpoints/ablation/$name-300k.metrics.jsonl
  [ -f "$f" ] && "$py" -m activenav.app.plot_training "$f" "docs/training_$name-300k.png"
done
[ -f checkpoints/expo_2m/metrics.jsonl ] && "$py" -m activenav.app.plot_training checkpoints/expo_2m/metrics.jsonl docs/training_2m.png
exit 0
