# dagger: a student MLP imitating the privileged NMPC (ballbeam_gym.agents.dagger), trained with
# ballbeam-train --config dagger --seeds 0-4. The teacher knows the episode's true plant, exact state
# and the reference ahead; the student sees the rig's measurements (1 ms samples: noise, delay, ADC,
# encoder) through the interface below and decides every 20 ms, like the teacher.
algo: dagger
n_timesteps: 100000          # labelled decisions (20 ms each) over all iterations, at least
n_envs: 8                    # episodes collected at once
quality: rig
agent:
  reference_rates: true      # BallBeam-v1: y_d's exact derivatives
  observation: both          # features of the last sample and of the window's mean
  history: 10                # and of the ten windows before (200 ms): enough to identify the plant
  error_integral: true
  previous_output: true
  action: direct             # the label is the teacher's voltage / u_max
distribution: common
dagger:
  iterations: 5              # a share of 20 000 each, in whole batches of eight 20 s episodes: 24 000
                             # in each of the first four, 8 000 in the last (104 000 in all)
  beta: [1.0, 0.5, 0.25, 0.0]  # the teacher's share of the driving decisions; the last repeats
  epochs: 20
  batch_size: 256
  learning_rate: 0.001
  teacher_horizon: 15        # 0.3 s: the default nmpc's horizon (the oracle's 0.5 s costs 4x per solve)
  net_arch: [256, 256]
  activation: relu
