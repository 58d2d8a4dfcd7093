# Stable-Baselines3 SAC on BallBeam-v0, in the RL Zoo's layout (one block per env id).
# env_kwargs go to ballbeam_gym's BallBeamVectorEnv; the rest to SAC (policy_kwargs to the policy).
BallBeam-v0:
  n_timesteps: 200000
  policy: MlpPolicy
  n_envs: 8
  learning_rate: 0.0003
  buffer_size: 300000
  learning_starts: 5000
  batch_size: 256
  gamma: 0.99
  tau: 0.005
  train_freq: 1
  gradient_steps: 8
  ent_coef: auto
  policy_kwargs:
    net_arch: [256, 256]
  env_kwargs:
    frame_skip: 20
    randomize_ball: true
    ball_mass_range: [0.018, 0.032]
    ball_radius_range: [0.008, 0.010]
    target: random
    target_range: [0.1, 0.3]
    x0_low: [0.02, -0.1, -0.09, -0.3]
    x0_high: [0.38, 0.1, 0.09, 0.3]
    disturbance: random
