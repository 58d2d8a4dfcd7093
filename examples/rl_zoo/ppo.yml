# Stable-Baselines3 PPO on BallBeam-v0: an RL Zoo hyperparameter file (one block per env id), read
# unchanged by `python -m rl_zoo3.train --algo ppo --env BallBeam-v0 --gym-packages ballbeam_gym
# --conf-file examples/rl_zoo/ppo.yml`. It trains the design of agents/configs/ppo.yml in RL Zoo
# (the project's own trainer, python -m ballbeam_gym.agents.train, reads that config instead).
# Only RL Zoo's keys: env_kwargs go to the env (gym.make per env), env_wrapper wraps it, the rest
# go to the algorithm (policy_kwargs to the policy). The evaluation period is RL Zoo's --eval-freq.
# A command-line --env-kwargs replaces the whole env_kwargs block in RL Zoo: do not pass one to train.
# The agent acts every 20 ms (frame_skip 20) and holds its voltage over the env's 1 ms steps.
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
  env_wrapper: ballbeam_gym.features.FeatureWrapper   # observations -> features, actions in [-1, 1] -> volts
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
