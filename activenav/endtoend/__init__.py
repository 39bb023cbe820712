"""End-to-end navigation agents (MultiON / DD-PPO baselines): their action spaces, observations and
networks. Trained by activenav.learn.nav_env + activenav.learn.ppo."""
