"""activenav: active-camera multi-object navigation (MultiON) on a CPU."""

__version__ = "0.1.0"

from gymnasium.envs.registration import register as _register

_register(id="activenav/MultiON-v0", entry_point="activenav.env:MultiONEnv",
          kwargs={"max_steps": None}, max_episode_steps=500)
