version: 1
name: 004-obstacle
description: >
  Seed 004's supervisor at work: obstacles enter the follower's sensitivity sphere during travel.
  The leader drives straight along the x axis at 0.4 m/s; the follower keeps d_d = 1 m at
  psi_d = 150 deg (behind-left). A robot crossing from the left (open loop, 0.3 m/s) passes just
  ahead of the follower: it enters the sensitivity sphere (case 6), the supervisor stops the
  follower (q21 -> q20), and tracking resumes when the sphere is clear. Later a post on the left of
  the follower's path is seen by the left sonars (cases 2/4: bearing offsets +alpha/+2alpha move the
  slot to the right) until it is passed.
world:
  obstacles:
    - circle: {center: [11.0, 1.15], radius: 0.2}
      id: post
robots:
  - name: leader
    model: diffdrive
    preset: pioneer3dx
    start: [0.0, 0.0, 0.0]
    controller: {type: open_loop, v: 0.4, omega: 0.0}
  - name: follower
    model: diffdrive
    preset: pioneer3dx
    start: [-1.07, 0.5, 0.0]
    controller:
      type: formation_follower
      leader: leader
      distance: 1.0
      bearing: 150 deg
  - name: walker
    model: diffdrive
    preset: pioneer3dx
    start: [3.4, 3.0, -90 deg]
    controller: {type: open_loop, v: [[0.0, 0.0], [2.0, 0.3], [16.0, 0.0]], omega: 0.0}
sim:
  dt: 0.1
  duration: 40.0
  integrator: exact
  stop: duration
