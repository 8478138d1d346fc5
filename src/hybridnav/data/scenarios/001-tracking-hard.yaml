version: 1
name: 001-tracking-hard
description: >
  Seed 001 (Benzerrouk, Adouane, Martinet et al. ~2009) Figs. 13-15: trajectory tracking of the
  line y = 0 with limit-cycle avoidance and hard switching (Fig. 5: TT -> OA when D_RO <= R_s,
  OA -> TT when D_RO > R_s). The paper's numbers are not legible; this is the docs/seed000_001.md §1.4 [D]
  scene: start (0, 0.3, 0); obstacle Q = (5, 0) with R_O = 0.4 and xi = 0.3 (R_s = 0.7);
  K = 0.5; k1 = k2 = 2; OA omega = 8 (theta_d - theta) (no feed-forward); R_c = R_s. The robot
  radius 0.15 m is a [D] choice (xi covers "robot size + margin"). dt = 5 ms: the reference switch
  times are reproduced to the hundredth of a second at this step (at 10 ms they drift by up to 0.07 s).
world:
  obstacles:
    - circle: {center: [5.0, 0.0], radius: 0.4}
      id: Q
robots:
  - name: robot
    model: unicycle
    radius: 0.15
    start: [0.0, 0.3, 0.0]
    controller:
      type: tracking_limit_cycle
      reference: {line: [0.0, 1.0, 0.0]}
      speed: 0.5
      switching: hard
      gains: {k1: 2.0, k2: 2.0, Kp: 8.0, heading_feedforward: false, xi: 0.3, epsilon: 0.3,
              v_max: 0.5, K_theta: 2.0, k_theta: 2.0, delta_P: 0.05}
sim:
  dt: 0.005
  duration: 20.0
  integrator: rk4
  stop: duration
verify:
  horizon: 20.0  # the whole mission (sim.duration)
  initial_box:
    robot: {x: 0.02, y: 0.02, theta: 0.01}
  max_splits: 1
