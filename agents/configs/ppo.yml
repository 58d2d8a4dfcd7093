# ppo: Stable-Baselines3 PPO deciding every 20 ms on the last measurement alone (with
# BallBeam-v1's exact derivatives of the setpoint): the plain design, trained on the common
# distribution (the rig model in every episode, noise in half). Trained by
# `ballbeam-train --config ppo --seeds 0-4`; the format is documented in
# ballbeam_gym/agents/train.py. (examples/rl_zoo/ppo.yml trains the v0 design in RL Zoo.)
algo: ppo
n_timesteps: 2000000         # decisions (20 ms each), summed over the envs
n_envs: 64
eval_freq: 100000
quality: rig
agent:
  reference_rates: true
  observation: last
  previous_output: false
  action: direct
distribution: common         # ballbeam_gym.lab.distribution: the one training and tuning distribution
env_kwargs:                  # on top of it
  reward_weights:
    stop_penalty: 10.0       # touching a stop costs more than any faster transient earns
policy_kwargs:
  net_arch: [128, 128]
  log_std_init: -1.0
algo_kwargs:
  n_steps: 256
  batch_size: 1024
  n_epochs: 10
  learning_rate: 0.0003
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
