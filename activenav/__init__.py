"""activenav: active-camera multi-object navigation (MultiON) on a CPU."""

__version__ = "0.1.0"

import os as _os
from pathlib import Path as _Path

# numba's cache=True (planners.astar) writes compiled code beside the package, i.e. into the
# installed source tree; send it to the user's cache instead, unless they chose a folder.
_os.environ.setdefault("NUMBA_CACHE_DIR", str(_Path(_os.environ.get("XDG_CACHE_HOME", _Path.home() / ".cache"))
                                              / "activenav" / "numba"))

from gymnasium.envs.registration import register as _register

_register(id="activenav/MultiON-v0", entry_point="activenav.env:MultiONEnv",
          kwargs={"max_steps": None}, max_episode_steps=500)
_register(id="activenav/CameraTraining-v0", entry_point="activenav.learn.camera_gym_env:CameraTrainingGymEnv")
