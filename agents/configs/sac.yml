# sac: Stable-Baselines3 SAC on the plant as it is (no rig model), deciding every 20 ms on the last
# observation alone: the plain design of the first shipped agents. Trained by
# `python -m ballbeam_gym.agents.train --config sac`; the format is documented in
# ballbeam_gym/agents/train.py. (examples/rl_zoo/sac.yml trains the same design in RL Zoo.)
algo: sac
n_timesteps: 300000          # decisions (20 ms each), summed over the envs
n_envs: 8
eval_freq: 25000
quality: plain               # the bar of ballbeam_gym.agents.quality that --ship applies
agent:                       # ballbeam_gym.agents.policy.AgentSpec: what travels with the policy
  observation: last          # the features of the last observation
  previous_output: false
  action: direct             # u = a u_max
rig: null                    # the plant as it is
env_kwargs:                  # the 1 ms BallBeamVectorEnv
  randomize_ball: true       # m_B in [0.018, 0.032] kg, R in [0.008, 0.010] m
  target: random             # y_d in [0.1, 0.3] m
  x0_low: [0.02, -0.1, -0.09, -0.3]
  x0_high: [0.38, 0.1, 0.09, 0.3]
  disturbance: random        # half the episodes: a pulse of up to 0.04 N for 0.05-0.2 s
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
