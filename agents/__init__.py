"""Stable-Baselines3 agents trained on BallBeam-v0 (see issue 5)."""
