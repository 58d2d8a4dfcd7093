# td3: Stable-Baselines3 TD3 on the plant as it is (no rig model), deciding every 20 ms on the last
# observation alone: the plain design of the first shipped agents. Trained by
# `python -m ballbeam_gym.agents.train --config td3`; the format is documented in
# ballbeam_gym/agents/train.py. (examples/rl_zoo/td3.yml trains the same design in RL Zoo.)
algo: td3
n_timesteps: 300000          # decisions (20 ms each), summed over the envs
n_envs: 8
eval_freq: 25000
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
action_noise:                # exploration noise on the normalised action, as in the RL Zoo
  type: normal
  std: 0.1
policy_kwargs:
  net_arch: [128, 128]
algo_kwargs:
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
