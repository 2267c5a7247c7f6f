"""Reinforcement learning with stable-baselines3: observations, envs, training, policy agents."""
