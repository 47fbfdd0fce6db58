# Paper section VI.C.1: hold the initial CoM, attitude and joints with the reaction law
# (zero bounce); a constant force [-4, -10, -6] N in T acts on link5 from 1.5 s for 1 s.
# The point is on link5's surface at mid-length (z = l5/2 = 0.095 m, radius 0.04 m), on
# the side the force pushes into, so the line of action enters the link there
# (computed at the initial configuration, where link5 is pitched by -0.6 rad about y).
name: observer_validation
duration: 4.0
seed: 1
noise: true
actuator_nonidealities: true
controller: hold
contacts:
  - type: applied_force
    link: link5
    point: [0.022239840, 0.033247404, 0.095]
    force: [-4.0, -10.0, -6.0]
    frame: world
    start: 1.5
    duration: 1.0
