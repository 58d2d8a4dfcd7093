# dagger-ppo pilot b (docs/agents.md, RL fine-tuning): the shipped dagger-ppo.yml with the changes marked 'pilot b'.
algo: ppo
n_timesteps: 400000          # decisions (20 ms each), summed over the envs; the critic's first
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
env_kwargs:
  reward_weights:
    stop_penalty: 10.0
    precision_scale: 0.002     # pilot b: the narrow term pays for the last 2 mm
    precision_weight: 0.7      # pilot b
policy_kwargs:
  net_arch: [256, 256]       # the critic's; the actor's are the student's
  log_std_init: -2.0         # exploration std 0.14 of the supply: the student is already close
algo_kwargs:
  n_steps: 256
  batch_size: 1024
  n_epochs: 5
  learning_rate: 0.00002      # pilot b (3e-5 in dagger-ppo.yml)
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.1
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  target_kl: 0.01            # pilot b
