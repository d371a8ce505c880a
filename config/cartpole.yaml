# Every parameter of the cartpole system at its default (thesis values where the thesis
# gives them). Load with: ros2 run smc_control cartpole_sim --ros-args --params-file
# config/cartpole.yaml, or smc_control simulate --system cartpole --params config/cartpole.yaml.
# Scenario defaults (e.g. the Liu arm for rbf_smc) apply only where this file is not loaded.
/**:
  ros__parameters:
    rate: 1000.0
    clock_rate: 100.0
    plant: {linear: false, M: 1.0, m: 0.1, l: 0.5, I: 0.008333333333333333, b: 0.1, g: 9.8, disturbance: false,
      disturbance_amplitude: 1.0, disturbance_omega: 2.0}
    reference:
      kind: step
      amplitude: [0.5, 0.0]
      omega: [0.0, 0.0]
      phase: [0.0, 0.0]
      offset: [0.0, 0.0]
      step_time: 0.0
cartpole_sim:
  ros__parameters:
    controller: smc
    substeps: 1
    duration: 10.0
    effort_limit: 100.0
    initial_state: [0.0, 0.0, 0.0, 0.0]
    state_limit: 1000.0
    mode: lockstep
    real_time_factor: 1.0
    bag: ''
    peer_timeout: 30.0
    watchdog_periods: 20
    plant_only: false
    thread_priority: 0
    switch_at: -1.0
    switch_strictness: strict
    switch_to: ''
    publish_tf: true
    wait_for_recorder: false
smc:
  ros__parameters:
    poles: [-2.0, -3.0, -4.0]
    k: 5.0
    eta: 0.5
    min_input_gain: 0.05
    switching: sign
    boundary_layer: 0.05
    st_alpha: [2.0]
    st_beta: [5.0]
rbf_smc:
  ros__parameters:
    poles: [-2.0, -3.0, -4.0]
    k: 5.0
    eta: 0.5
    min_input_gain: 0.05
    switching: sign
    boundary_layer: 0.05
    st_alpha: [2.0]
    st_beta: [5.0]
    gamma: 20.0
    adapt: true
    state_scale: [0.5, 0.2, 1.0, 1.0]
    nodes_per_input: 3
    width: 1.0
