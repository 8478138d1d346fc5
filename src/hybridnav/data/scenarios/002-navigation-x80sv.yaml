version: 1
name: 002-navigation-x80sv
description: >
  Seed 002 Fig. 25b (experiment, Dr Robot X80SV): from (0, 0, 0) to the target (2, 0, 0) at v0 =
  0.5 m/s past a box [R: the layout is not given]. Preset x80sv (L = 0.26 m, R = 0.085 m, 1 m/s,
  body radius 0.19 m). The X80SV's seven IR sensors are modelled [D] as rays from the body edge at
  90, 55, 25, 0, -25, -55 and -90 deg with the Sharp GP2Y0A21 range 0.1 - 0.8 m. The paper's
  'position PID 1000 / 1000 / 5' and 'velocity PID 10 / 0 / 1' act on the motor encoders and are
  not comparable with a heading loop [R]; the heading PID is 8 / 0.01 / 0.1 capped at 5 rad/s so
  the robot keeps moving while it turns. The Khepera III thresholds are scaled to the larger robot
  [D] (Delta = 0.35 m, unsafe 0.15 m, d_fw = 0.55 m, a = 2.5 m^-2). Reported: final pose (2.0197
  or 2.00197 [R], 0.0266, 0.0096).
world:
  bounds: [[-0.8, -1.8], [2.8, 1.8]]
  obstacles:
    - polygon: {points: [[0.9, -0.3], [1.2, -0.3], [1.2, 0.4], [0.9, 0.4]]}
      id: box
robots:
  - name: x80sv
    preset: x80sv
    start: [0.0, 0.0, 0.0]
    sensors:
      - range_ring:
          name: x80sv_ir
          max_range: 0.8
          min_range: 0.1
          rays:
          - [0.0, 0.19, "90 deg"]
          - [0.109, 0.1556, "55 deg"]
          - [0.1722, 0.0803, "25 deg"]
          - [0.19, 0.0, "0 deg"]
          - [0.1722, -0.0803, "-25 deg"]
          - [0.109, -0.1556, "-55 deg"]
          - [0.0, -0.19, "-90 deg"]
    controller:
      type: gtg_ao_fw
      goal: [2.0, 0.0]
      goal_radius: 0.05
      sensor: x80sv_ir
      mapping: pid
      gains:
        v0: 0.5
        a: 2.5
        c_ao: 0.1
        eps_ao: 0.1
        beta: 2.0
        d_at_obstacle: 0.35
        d_unsafe: 0.15
        d_safe: 0.22
        d_blend: 0.6
        d_fw: 0.55
        k_fw: 4.0
        d_wall_max: 0.85
        progress_margin: 0.03
        heading: {K_p: 8.0, K_i: 0.01, K_d: 0.1, output_limit: 5.0}
sim:
  dt: 0.01
  duration: 60.0
  integrator: rk4
