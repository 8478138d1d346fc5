version: 1
name: 004-case-1
description: >
  Seed 004 (Cernega & Solea, ICANN 2010), simulation case I (Figs. 6-9): the leader drives a circle
  (v1 = 0.4 m/s, omega1 = 0.1 rad/s) from (0, 0, 0); the follower starts at (-1, -1, 0) and keeps
  d_d = 1 m, psi_d = 135 deg (behind-left) with the sliding-mode law sampled every Ts = 0.1 s under
  the sonar supervisor. Both robots are Pioneer 3-DX (wheel saturation, six front sonars). Gains are
  the docs/seed004.md §4.6 [D] defaults. Reported: d and psi errors -> 0; docs/seed004.md §4.7: v2 -> 0.336, omega2 -> 0.1.
world:
  obstacles: []
robots:
  - name: leader
    model: diffdrive
    preset: pioneer3dx
    start: [0.0, 0.0, 0.0]
    controller:
      type: open_loop
      v: 0.4
      omega: 0.1
  - name: follower
    model: diffdrive
    preset: pioneer3dx
    start: [-1.0, -1.0, 0.0]
    controller:
      type: formation_follower
      leader: leader
      distance: 1.0
      bearing: 135 deg
      period: 0.1
sim:
  dt: 0.1
  duration: 20.0
  integrator: exact
  stop: duration
verify:
  horizon: 5.0
  initial_box:
    follower: {x: 1.0e-5, y: 1.0e-5, theta: 1.0e-5}
