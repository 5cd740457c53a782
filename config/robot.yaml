# Robot and pipe-rack description (numbers and sources: docs/ROBOT.md). Source of urdf/piperack.urdf and
# urdf/pipe_rack.urdf: regenerate with `piperack urdf` after any change (a test checks they agree).
# Units: m, kg, kg m^2 (about the part's CoM), rad, N m. Positions of rover parts in the rover frame S.
/**:
  ros__parameters:
    robot:
      rover:
        body_mass: 2.8
        body_inertia: 0.108
        body_size: [0.26, 0.16, 0.05]
        bogie_mass: 1.2
        bogie_inertia: 0.002
        bogie_x: [-0.06, 0.06]
        bogie_z: -0.07
        plate_mass: 0.01
        plate_inertia: 1.0e-5
        wheel_mass: 1.35
        wheel_inertia: 0.0008
        wheel_radius: 0.035
        wheel_width: 0.02
        wheel_x: [-0.084, 0.1322]
        wheel_y: 0.0878
        wheel_z: -0.1134
        wheel_torque_limit: 1.0
        wheel_velocity_limit: 100.0
      arm:
        turret_position: [-0.0101, 0.0077, 0.155]
        first_module_offset: [-0.180, 0.0, 0.0224]
        n_modules: 18
        module_pitch: 0.0525
        probe_offset: [-0.033, 0.0, 0.024]
        probe_length: 0.02
        probe_radius: 0.008
        turret_mass: 0.0518
        tilt_mass: 0.2540
        module_mass: 0.02
        probe_mass: 0.02
        module_inertia: 6.0e-4
        turret_inertia: 2.0e-5
        tilt_inertia: 2.0e-4
        probe_inertia: 1.0e-6
        module_size: 0.055
        turret_limit: 3.141592653589793
        tilt_limit: 1.5707963267948966
        module_limit: 1.05
        wrist_limit: 1.396
        effort_limit: 10.0
        velocity_limit: 1.57
        joint_friction: 0.05
    rack:
      support:
        center: [-1.23, 2.0276]
        radius: 0.1368
        length: 3.5
      inspected:
        center: [-1.71, 2.0276]
        radius: 0.1368
        length: 3.5
