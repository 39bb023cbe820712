"""Learning: recurrent PPO over vectorised envs, the camera-training env (also as a Gymnasium env),
and the OccAnt anticipation data and trainer."""
