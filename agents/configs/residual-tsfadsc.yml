# residual-tsfadsc: SAC learning a bounded correction to TSFADSC's voltage on the 1 ms rig model
# (ballbeam-train --config residual-tsfadsc), the format is documented in
# ballbeam_gym/agents/train.py. TSFADSC runs on every 1 ms measurement with its default design (Table I);
# the agent decides every 20 ms a correction y, |y| <= 2 V, held in between: u = clip(u_TSFADSC + y).
algo: sac
n_timesteps: 300000          # decisions (20 ms each), summed over the envs
n_envs: 16
eval_freq: 25000
quality: rig                 # the bar of ballbeam_gym.agents.quality that --ship applies
agent:                       # ballbeam_gym.agents.policy.AgentSpec: what travels with the policy
  reference_rates: true      # BallBeam-v1: the setpoint's exact derivatives
  observation: mean          # features of the mean of the 20 measurements since the last decision
  history: 1                 # and of the window before
  error_integral: true       # the tracking error's integral (without it the correction's bias
                             # moved TSFADSC's equilibrium: 2 mm off the setpoint)
  previous_output: true      # the correction it holds now
  action: lowpass            # y = y_prev + 0.5 (a 2 V - y_prev) per decision
  lowpass_alpha: 0.5
  residual_base: tsfadsc
  residual_bound_v: 2.0
objective:                   # ballbeam_gym.agents.envs.DecisionVecEnv
  rate_l1: 0.5               # per decision, 0.5 |dy| / 2 V
  output_l2: 0.05            # and 0.05 (y / 2 V)^2: no correction where it gains nothing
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
