# dagger-ppo pilot c (docs/agents.md, RL fine-tuning): the shipped dagger-ppo.yml with the changes marked 'pilot c'.
algo: ppo
n_timesteps: 250000          # pilot c (400 000 in dagger-ppo.yml)
n_envs: 64
eval_freq: 49152             # three rollouts between validations
quality: rig
agent:
  reference_rates: true
  observation: both
  history: 10
  error_integral: true
  previous_output: true
  action: direct
distribution: common
init:
  family: dagger
  critic_decisions: 98304    # six rollouts with the actor frozen
objective:
  rate_l1: 0.12              # pilot c: J's price of the voltage's variation (100 V/s = 1 mm)
env_kwargs:
  reward_weights:            # pilot c: r = exp(-|e| / 5 cm) ~ 1 - 20 |e|, J's weights on that scale
    precision_weight: 0.0
    voltage_weight: 0.0
    stop_penalty: 50.0       # J: a whole episode on a stop = 50 mm
    termination_penalty: 1000.0
policy_kwargs:
  net_arch: [256, 256]       # the critic's; the actor's are the student's
  log_std_init: -2.0         # exploration std 0.14 of the supply: the student is already close
algo_kwargs:
  n_steps: 256
  batch_size: 1024
  n_epochs: 5
  learning_rate: 0.00003
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.1
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
