# Every parameter of the arm system at its default (thesis values where the thesis
# gives them). Load with: ros2 run smc_control arm_sim --ros-args --params-file
# config/arm.yaml, or smc_control simulate --system arm --params config/arm.yaml.
# Scenario defaults (e.g. the Liu arm for rbf_smc) apply only where this file is not loaded.
/**:
  ros__parameters:
    rate: 1000.0
    clock_rate: 100.0
    plant:
      model: point_mass
      m1: 1.0
      m2: 1.0
      l1: 1.0
      l2: 1.0
      p: [2.9, 0.76, 0.87, 3.04, 0.87]
      g: 9.8
      friction: false
      friction_coeff: 0.02
      disturbance: false
      disturbance_amplitude: 0.2
    reference:
      kind: sine
      amplitude: [1.0, 1.0]
      omega: [3.141592653589793, 3.141592653589793]
      phase: [0.0, 1.5707963267948966]
      offset: [0.0, 0.0]
      step_time: 0.0
arm_sim:
  ros__parameters:
    controller: smc
    substeps: 1
    duration: 10.0
    effort_limit: 1000.0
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
    lambda: [10.0, 10.0]
    k: [5.0, 5.0]
    switching: sign
    boundary_layer: 0.05
    st_alpha: [5.0, 5.0]
    st_beta: [20.0, 20.0]
rbf_smc:
  ros__parameters:
    lambda: [5.0, 5.0]
    kv: [50.0, 50.0]
    eps_n: 0.2
    b_d: 0.1
    gamma: 100.0
    adapt: true
    network: shared
    centres: reference
    centre_range: 1.0
    input_scaling: ranges
    n_nodes: 16
    width: 0.8
    error_scale: 1.0
    error_rate_scale: 5.0
    initial_weight: 0.0
    weights_file: ''
    save_weights: ''
    switching: sign
    boundary_layer: 0.05
    st_alpha: [5.0, 5.0]
    st_beta: [20.0, 20.0]
computed_torque:
  ros__parameters:
    kp: [64.0, 64.0]
    kd: [16.0, 16.0]
backstepping:
  ros__parameters:
    c1: [5.0, 5.0]
    c2: [5.0, 5.0]
    eta: [1.0, 1.0]
    switching: sign
    boundary_layer: 0.05
    st_alpha: [5.0, 5.0]
    st_beta: [20.0, 20.0]
