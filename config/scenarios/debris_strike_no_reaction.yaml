# debris_strike.yaml without reaction: the nominal controller (joints and attitude held,
# CoM free) alone, as collision_handling_no_reaction.yaml is to collision_handling.yaml.
name: debris_strike_no_reaction
duration: 6.0
seed: 1
noise: true
actuator_nonidealities: true
controller: nominal
contacts:
  - type: obstacle
    shape: sphere
    center: [0.0134, -0.1062, 1.1993]     # in T at t = 0 [m]
    velocity: [0.0376, 0.0249, -0.0211]   # in T [m/s]
    mass: 13.0                            # [kg]: free-flying
    radius: 0.05
    stiffness: 2000.0
    damping: 20.0
