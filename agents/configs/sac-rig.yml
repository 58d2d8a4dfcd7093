# sac-rig: SAC on the 1 ms rig model (ballbeam-train --config sac-rig --seeds 0-4), the format is
# documented in ballbeam_gym/agents/train.py. The agent decides every 20 ms; its output is held over the
# 1 ms env under the rig (ADC, encoder, velocity filters, PWM, position noise, 0-3 ms of delay) of
# the common distribution.
algo: sac
n_timesteps: 300000          # decisions (20 ms each), summed over the envs
n_envs: 16
eval_freq: 25000
quality: rig                 # the bar of ballbeam_gym.agents.quality that --ship applies
agent:                       # ballbeam_gym.agents.policy.AgentSpec: what travels with the policy
  reference_rates: true      # BallBeam-v1: the setpoint's exact derivatives
  observation: mean          # features of the mean of the 20 measurements since the last decision
  history: 2                 # and of the two windows before
  error_integral: true       # the tracking error's integral (integral action: no offset)
  previous_output: true      # the voltage it holds now
  action: lowpass            # u = u_prev + 0.5 (a u_max - u_prev) per decision (0.3 was too slow
  lowpass_alpha: 0.5         # to catch case 2's ball, 2 cm from the end on a tilted beam)
objective:                   # ballbeam_gym.agents.envs.DecisionVecEnv
  rate_l1: 0.5               # per decision, 0.5 |du| / u_max: prices the voltage's total variation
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
  gradient_steps: 8          # per vector step of 16 decisions: one update per two samples
  ent_coef: auto
  use_sde: true              # gSDE: exploration noise smooth in time, resampled every 8 decisions
  sde_sample_freq: 8
