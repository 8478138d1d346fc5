version: 1
name: 002-follow-circle
description: >
  Seed 002 Fig. 24, Corke's circle following: a pursuit point moves counter-clockwise on the unit
  circle at 0.2 Hz; the speed is a PID (paper 1 / 0.5 / 0) on the following error
  e = ||p* - p|| - d*, whose integral holds the speed (about 1.26 m/s) once e = 0. [D]: following
  distance d* = 0.05 m, heading gain K_h = 5, start (0, 0, 0) at the centre, pursuit point
  starting at (1, 0); no actuator limits (Corke's 1 m/s would not let the robot keep up).
world:
  obstacles: []
robots:
  - name: robot
    model: unicycle
    radius: 0.2
    start: [0.0, 0.0, 0.0]
    controller:
      type: follow_circle
      center: [0.0, 0.0]
      radius: 1.0
      frequency: 0.2
      gains: {K_p: 1.0, K_i: 0.5, K_d: 0.0, K_h: 5.0, distance: 0.05}
sim:
  dt: 0.01
  duration: 30.0
  integrator: rk4
  stop: duration
