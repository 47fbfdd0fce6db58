# Paper section VI.C.2: the nominal coordinated controller moves the end effector along
# +y (trapezoidal velocity, 0.30 m at 5 cm/s from 0.5 s), link5 hits a fixed sphere at
# about 3 s, the observer detects and isolates the contact, and the mode switcher hands
# over to the reaction controller (bounce 0.60 m / 0.26 rad along the estimated force).
name: collision_handling
duration: 12.0
seed: 1
noise: true
actuator_nonidealities: true
controller: nominal_with_reaction
nominal_task:
  type: ee_trapezoid
  axis: [0, 1, 0]
  distance: 0.30
  max_speed: 0.05
  start: 0.5
contacts:
  - type: obstacle
    shape: sphere
    center: [0.058, 0.177, 1.374]     # in T: 5 cm beyond link5's surface at t = 3 s
    radius: 0.05
    stiffness: 2000.0
    damping: 20.0
