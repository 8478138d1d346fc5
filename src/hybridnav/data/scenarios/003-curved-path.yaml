version: 1
name: 003-curved-path
description: >
  Seed 003 on a curved path: waypoints (0, 0), (10, 0), (16, 6), (26, 6) with clothoid corner
  blends (smallest radius 2 m); one circle (R = 0.6 m) on the first straight at x = 6 and one at
  the middle of the diagonal leg, 0.3 m to its right. The path ends: the robot stops within
  goal_radius of (26, 6) or once it has passed it (mode at_goal).
world:
  obstacles:
    - circle: {center: [6.0, 0.0], radius: 0.6}
      id: first
    - circle: {center: [13.21, 2.79], radius: 0.6}
      id: second
robots:
  - name: robot
    model: unicycle
    radius: 0.2
    start: [0.0, -0.5, 0.3]
    sensors:
      - range_ring: {preset: belt32}
    controller:
      type: path_following_dvz
      path: {waypoints: [[0.0, 0.0], [10.0, 0.0], [16.0, 6.0], [26.0, 6.0]], corner_radius: 2.0}
      speed: 1.0
      goal_radius: 0.1
sim:
  dt: 0.01
  duration: 60.0
  integrator: euler
  stop: goal_reached
