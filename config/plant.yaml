# PyBullet plant (docs/PLANT.md). Units: Hz, s, N m, rad, m. Loaded strictly into
# piperack.sim.params.PlantParams (section "plant" of node "plant_node").
# The controllers' model error (the paper's +50 % mass) is not here: it belongs to the controllers.
plant_node:
  ros__parameters:
    plant:
      physics_rate: 1000.0
      control_period: 0.01
      solver_iterations: 50
      mu: 0.85
      arm_mu: 0.3
      joint_friction: 0.05
      wheel_torque_limit: 1.0
      arm_torque_limit: 10.0
      initial_theta: -0.1745
      initial_arm_configuration: [1.617292, 0.0, -1.048558, -0.685437, -0.685600, -0.187654, 0.145120,
                                  0.819120, 0.684239, 0.673976, 0.611773, 0.476894, 0.103673, 0.145142,
                                  -0.093410, 0.414690, 0.041469, 0.031206, -0.031206, 0.146241, 0.0]
      hold_rover: false
      gui: false
      noise:
        seed: 0
        theta: 0.01
        theta_dot: 0.0
        rover_position: 0.0
        rover_velocity: 0.0
        joint_position: 0.0
        joint_velocity: 0.0
        wrench_force: 0.0
        wrench_torque: 0.0
      fall:
        theta_limit: 0.5236
        wheel_off_time: 0.05
        body_contact: true
