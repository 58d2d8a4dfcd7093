# Stable-Baselines3 SAC on BallBeam-v0: an RL Zoo hyperparameter file (one block per env id), read
# unchanged by `python -m rl_zoo3.train --algo sac --env BallBeam-v0 --gym-packages ballbeam_gym
# --conf-file examples/rl_zoo/sac.yml`. It trains the design of agents/configs/sac.yml in RL Zoo
# (the project's own trainer, python -m ballbeam_gym.agents.train, reads that config instead).
# Only RL Zoo's keys: env_kwargs go to the env (gym.make per env), env_wrapper wraps it, the rest
# go to the algorithm (policy_kwargs to the policy). The evaluation period is RL Zoo's --eval-freq.
# A command-line --env-kwargs replaces the whole env_kwargs block in RL Zoo: do not pass one to train.
# The agent acts every 20 ms (frame_skip 20) and holds its voltage over the env's 1 ms steps.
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
  gradient_steps: 4        # per vector step of 8 transitions: one update per two samples
  ent_coef: auto
  env_wrapper: ballbeam_gym.features.FeatureWrapper   # observations -> features, actions in [-1, 1] -> volts
  policy_kwargs:
    net_arch: [128, 128]
  env_kwargs:
    frame_skip: 20
    randomize_ball: true                 # m_B in [0.018, 0.032] kg, R in [0.008, 0.010] m
    target: random                       # y_d in [0.1, 0.3] m
    x0_low: [0.02, -0.1, -0.09, -0.3]
    x0_high: [0.38, 0.1, 0.09, 0.3]
    disturbance: random                  # RandomPulse: half the episodes, up to 0.04 N for 0.05-0.2 s
    reward_weights:                      # the env's reward, stop penalty 10 per step (default 2):
      stop_penalty: 10.0                 # touching a stop costs more than any faster transient earns
