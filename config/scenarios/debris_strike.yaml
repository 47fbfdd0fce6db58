# Beyond the paper: a free-flying 13 kg sphere (debris, a released tool) drifting at
# 5 cm/s hits link4 of the robot at rest at 2.81 s (drawn by `spacebot sweep reaction
# --obstacle free`, seed 0, contact 13, for a point of link3: link4 is in the way). The robot
# holds its joints and attitude with its CoM free (the nominal controller with no
# task); the observer detects and isolates the contact and the reaction escapes.
# debris_strike_no_reaction.yaml: the same without reaction.
name: debris_strike
duration: 6.0
seed: 1
noise: true
actuator_nonidealities: true
controller: nominal_with_reaction
contacts:
  - type: obstacle
    shape: sphere
    center: [0.0134, -0.1062, 1.1993]     # in T at t = 0 [m]
    velocity: [0.0376, 0.0249, -0.0211]   # in T [m/s]
    mass: 13.0                            # [kg]: free-flying
    radius: 0.05
    stiffness: 2000.0
    damping: 20.0
