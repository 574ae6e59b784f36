"""Learners: PPO (rsl-rl-lib), SAC, branching-dueling DQN and MAPPO, one file each, sharing ``common``."""
