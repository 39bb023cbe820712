"""The install of scripts/setup.sh, as the README's layout uses it: run from the folder that holds a
checkout named activenav/, Python must import the package, not the checkout folder as an empty
namespace package (which made the README's Gymnasium snippet fail with NamespaceNotFound)."""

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
