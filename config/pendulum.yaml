# Every parameter of the pendulum system at its default (thesis values where the thesis
# gives them). Load with: ros2 run smc_control pendulum_sim --ros-args --params-file
# config/pendulum.yaml, or smc_control simulate --system pendulum --params config/pendulum.yaml.
# Scenario defaults (e.g. the Liu arm for rbf_smc) apply only where this file is not loaded.
/**:
  ros__parameters:
    rate: 1000.0
    clock_rate: 100.0
    plant: {g: 9.8, mc: 1.0, m: 0.1, l: 0.5, disturbance: false, disturbance_amplitude: 0.1, disturbance_omega: 1.0}
    reference:
      kind: sine
      amplitude: [0.1]
      omega: [3.141592653589793]
      phase: [0.0]
      offset: [0.0]
      step_time: 0.0
pendulum_sim:
  ros__parameters:
    controller: smc
    substeps: 1
    duration: 10.0
    effort_limit: 500.0
    initial_state: [-0.05235987755982988, 0.0]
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
    c1: 35.0
    c2: 15.0
    eta: 0.2
    gain_offset: 0.0
    switching: sign
    boundary_layer: 0.05
    st_alpha: [2.0]
    st_beta: [5.0]
rbf_smc:
  ros__parameters:
    k1: 35.0
    k2: 35.0
    gamma1: 500.0
    gamma2: 0.5
    n: 0.1
    g_min: 1.0
    centres: [-0.5, -0.25, 0.0, 0.25, 0.5]
    width: 15.0
    initial_weight: 0.1
