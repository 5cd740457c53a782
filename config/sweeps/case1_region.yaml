# Region of attraction of Case 1 (Sec. 8.1): from which initial states (theta_0, theta_dot_0) the MPC
# brings the folded rover back to the top, for three wheel torque limits.  The report draws beside each
# map the bound the wheels' torque box implies (piperack.sweep.bound) and the MPC's 20 deg state bound.
# 3 x 11 x 9 = 297 cases of at most 4 s (a fall ends its case): under 15 minutes on two cores.
#   piperack sweep config/sweeps/case1_region.yaml --out runs/sweep-case1
description: Case 1 region of attraction over (theta_0, theta_dot_0) for wheel limits 0.5 / 0.75 / 1.0 N m
base: ../case1_stabilization.yaml
time_limit_s: 120
axes:
  wheel_limit:                     # eq. (9) [N m]: the MPC's box and the plant's clipping agree
    keys: [plant.wheel_torque_limit, mpc.wheel_torque_limit]
    values: [0.5, 0.75, 1.0]
  theta_0:                         # initial CoM angle [rad]
    keys: [plant.initial_theta, scenario.initial_theta]
    from: -0.4
    to: 0.4
    n: 11
  theta_dot_0:                     # initial rate, rolling without slip [rad/s]
    key: plant.initial_theta_dot
    from: -2.0
    to: 2.0
    n: 9
report:
  x: theta_0
  y: theta_dot_0
  bound: true
  marks:
    - {label: Case 1, at: {theta_0: -0.1745, theta_dot_0: 0.0, wheel_limit: 1.0}}
