# dagger: a student MLP imitating the privileged NMPC (ballbeam_gym.agents.dagger), trained with
# ballbeam-train --config dagger --seeds 0-4. The teacher knows the episode's true plant, exact state
# and the reference ahead; the student sees the rig's measurements (1 ms samples: noise, delay, ADC,
# encoder) through the interface below and decides every 20 ms, like the teacher.
algo: dagger
n_timesteps: 200000          # labelled decisions (20 ms each) over all iterations: 4000 env-s
n_envs: 8                    # episodes collected at once
quality: rig
agent:
  reference_rates: true      # BallBeam-v1: y_d's exact derivatives
  observation: both          # features of the last sample and of the window's mean
  history: 4                 # and of the four windows before (80 ms): rates, the plant's response
  error_integral: true
  previous_output: true
  action: direct             # the label is the teacher's voltage / u_max
distribution: common
dagger:
  iterations: 5
  beta: [1.0, 0.5, 0.25, 0.0]
  epochs: 20
  batch_size: 256
  learning_rate: 0.001
  teacher_horizon: 15        # 0.3 s: the default nmpc's horizon (the oracle's 0.5 s costs 4x per solve)
  net_arch: [256, 256]
  activation: relu
