# sac: Stable-Baselines3 SAC deciding every 20 ms on the last measurement alone (with
# BallBeam-v1's exact derivatives of the setpoint): the plain design, trained on the common
# distribution (the rig model in every episode, noise in half). Trained by
# `ballbeam-train --config sac --seeds 0-4`; the format is documented in
# ballbeam_gym/agents/train.py. (examples/rl_zoo/sac.yml trains the v0 design in RL Zoo.)
algo: sac
n_timesteps: 300000          # decisions (20 ms each), summed over the envs
n_envs: 8
eval_freq: 25000
quality: rig                 # the bar of ballbeam_gym.agents.quality that --ship applies
agent:                       # ballbeam_gym.agents.policy.AgentSpec: what travels with the policy
  reference_rates: true      # BallBeam-v1: the setpoint's exact derivatives
  observation: last          # the features of the last observation
  previous_output: false
  action: direct             # u = a u_max
distribution: common         # ballbeam_gym.lab.distribution: the one training and tuning distribution
env_kwargs:                  # on top of it
  reward_weights:
    stop_penalty: 10.0       # touching a stop costs more than any faster transient earns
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
  gradient_steps: 4          # per vector step of 8 decisions: one update per two samples
  ent_coef: auto
