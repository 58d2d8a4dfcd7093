# Stable-Baselines3 TD3 on BallBeam-v0, in the RL Zoo's layout (one block per env id).
# env_kwargs go to ballbeam_gym's BallBeamVectorEnv; the rest to TD3 (policy_kwargs to the policy).
BallBeam-v0:
  n_timesteps: 300000
  policy: MlpPolicy
  n_envs: 8
  learning_rate: 0.0003
  buffer_size: 300000
  learning_starts: 5000
  batch_size: 256
  gamma: 0.99
  tau: 0.005
  train_freq: 1
  gradient_steps: 4
  policy_delay: 2
  target_policy_noise: 0.1
  target_noise_clip: 0.3
  noise_type: normal      # exploration noise on the normalised action, as in the RL Zoo
  noise_std: 0.1
  eval_freq: 25000
  policy_kwargs:
    net_arch: [128, 128]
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
