"""The install of scripts/setup.sh, as the README's layout uses it: run from the folder that holds a
checkout named activenav/, Python must import the package, not the checkout folder as an empty
namespace package (which made the README's Gymnasium snippet fail with NamespaceNotFound)."""

import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def test_gymnasium_snippet_runs_from_the_folder_that_holds_the_checkout(tmp_path):
    (tmp_path / "activenav").symlink_to(REPO, target_is_directory=True)  # parent/activenav = the checkout
    code = ("import gymnasium as gym, activenav; "
            "env = gym.make('activenav/MultiON-v0', num_goals=1); env.reset(seed=0); env.close(); "
            "print(activenav.__file__)")
    done = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert Path(done.stdout.strip()) == REPO / "activenav" / "__init__.py"


def test_compiled_code_is_cached_outside_the_package(tmp_path):
    """numba's cache of the A* search goes to the user's cache folder, not into the source tree."""
    code = ("import activenav, numpy as np; from planners.astar import AStarPlanner; "
            "from planners.costmap import build_costmap; "
            "cm = build_costmap(np.zeros((20, 20), np.uint8), None, 0.08); "
            "print(len(AStarPlanner().plan((2, 2), (15, 15), cm)))")
    before = set((REPO / "planners").rglob("*.nbi"))  # other processes may have imported planners alone
    env = {**os.environ, "XDG_CACHE_HOME": str(tmp_path)}
    env.pop("NUMBA_CACHE_DIR", None)
    done = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr
    assert list((tmp_path / "activenav" / "numba").rglob("*.nbi"))  # the index of the cached function
    assert set((REPO / "planners").rglob("*.nbi")) <= before
