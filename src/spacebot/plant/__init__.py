"""Plant simulator: multibody (pinocchio) + VSCMG rotors + thrusters + contacts."""
