# td3: Stable-Baselines3 TD3 deciding every 20 ms on the last measurement alone (with
# BallBeam-v1's exact derivatives of the setpoint): the plain design, trained on the common
# distribution (the rig model in every episode, noise in half). Trained by
# `ballbeam-train --config td3 --seeds 0-4`; the format is documented in
# ballbeam_gym/agents/train.py. (examples/rl_zoo/td3.yml trains the v0 design in RL Zoo.)
algo: td3
n_timesteps: 300000          # decisions (20 ms each), summed over the envs
n_envs: 8
eval_freq: 25000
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
