# Stable-Baselines3 PPO on BallBeam-v0, in the RL Zoo's layout (one block per env id).
# env_kwargs go to ballbeam_gym's BallBeamVectorEnv; the rest to PPO (policy_kwargs to the policy).
BallBeam-v0:
  n_timesteps: 2000000
  policy: MlpPolicy
  n_envs: 64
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
  use_sde: false
  eval_freq: 100000
  policy_kwargs:
    net_arch: [128, 128]
    log_std_init: -1.0
  env_kwargs:
    frame_skip: 20
    randomize_ball: true
    target: random
    target_range: [0.1, 0.3]
    x0_low: [0.02, -0.1, -0.09, -0.3]
    x0_high: [0.38, 0.1, 0.09, 0.3]
    disturbance: random
    reward_weights:                      # the env's reward, stop penalty 10 per step (default 2):
      stop_penalty: 10.0                 # touching a stop costs more than any faster transient earns
