version: 1
name: 002-move-to-point
description: >
  Seed 002 (Armah et al. 2014) Fig. 21, Corke's move-to-point. Goal (5, 5); the paper's gains
  K_v = 8 and K_h = 4; 10 s; start (5, 9) read from the paper's "(5,9m) initial state", heading
  pi (the side the paper's final point lies on) [R]. Simulink limits [D] (Corke): |v| <= 1 m/s,
  |omega| <= 2 rad/s; Corke's 1 m/s^2 rate limit is left out because with K_v = 8 it makes the
  robot orbit the goal. Reported final point (4.9920, 5.0036).
world:
  obstacles: []
robots:
  - name: robot
    model: unicycle
    radius: 0.2
    limits: {v_max: 1.0, omega_max: 2.0}
    start: [5.0, 9.0, 3.141592653589793]
    controller:
      type: move_to_point
      goal: [5.0, 5.0]
      goal_radius: 0.001
      gains: {K_v: 8.0, K_h: 4.0}
sim:
  dt: 0.01
  duration: 10.0
  integrator: rk4
  stop: duration
