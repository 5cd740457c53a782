# Case 2 (Sec. 8.2, the robustness test) as a Monte Carlo study: the MPC's mass error, the wheel-pipe
# friction, the theta measurement noise and its seed drawn for every case.  The paper's run is one draw
# of this family (+50 % mass, mu 0.85, sigma 0.01 rad).  40 cases of 43.5 s with the planner: about
# 20 minutes on two cores; raise samples for a tighter interval (its width shrinks as 1/sqrt(samples)).
#   piperack sweep config/sweeps/case2_montecarlo.yaml --out runs/sweep-case2-mc
description: Case 2 over mass error, friction, theta noise and noise seeds (base case2_inspection.yaml)
base: ../case2_inspection.yaml
time_limit_s: 600
seed: 2024
samples: 40
axes:
  mass_scale:                      # robot mass in the MPC's model / true mass
    key: mpc.mass_scale
    uniform: [0.7, 1.7]
  mu:                              # wheel-pipe Coulomb friction
    key: plant.mu
    uniform: [0.6, 1.0]
  theta_noise:                     # sigma of the theta measurement noise [rad]
    key: plant.noise.theta
    uniform: [0.0, 0.02]
  noise_seed:                      # the plant's noise generator and the scenario's seed agree
    keys: [plant.noise.seed, scenario.seed]
    integers: [0, 100000]
report:
  worst: 5
