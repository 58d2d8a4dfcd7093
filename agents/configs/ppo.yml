# ppo: Stable-Baselines3 PPO on the plant as it is (no rig model), deciding every 20 ms on the last
# observation alone: the plain design of the first shipped agents. Trained by
# `python -m ballbeam_gym.agents.train --config ppo`; the format is documented in
# ballbeam_gym/agents/train.py. (examples/rl_zoo/ppo.yml trains the same design in RL Zoo.)
algo: ppo
n_timesteps: 2000000         # decisions (20 ms each), summed over the envs
n_envs: 64
eval_freq: 100000
quality: plain
agent:
  observation: last
  previous_output: false
  action: direct
rig: null
env_kwargs:
  randomize_ball: true
  target: random
  x0_low: [0.02, -0.1, -0.09, -0.3]
  x0_high: [0.38, 0.1, 0.09, 0.3]
  disturbance: random
  reward_weights:
    stop_penalty: 10.0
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
