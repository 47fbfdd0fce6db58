# Input of the URDF generator (python -m spacebot.model.urdf_gen): the paper's Table 1.
# config/robot.urdf is generated from this file and committed; a test checks they agree.
# Units: lengths [m], masses [kg], inertias [kg m^2] about the link CoM in the link frame.
base:
  name: base_link
  size: [1.2, 1.2, 1.2]        # cube centred on its frame (frame B at the base CoM)
  mass: 150.0
  inertia: [15.0, 21.8, 18.8]  # Ix Iy Iz
mount:                          # joint1 frame in base_link: the arm sits on the +z face
  xyz: [0.0, 0.0, 0.6]
  rpy: [0.0, 0.0, 0.0]
link_radius: 0.04               # collision cylinder radius of every arm link [m]
flange_length: 0.02             # length of link7's collision cylinder (Table 1 gives l7 = 0)
joint_limit: 3.1                # |q| limit written in the URDF [rad] (not enforced by the plant)
joint_effort: 20.0              # URDF effort limit [N m] (the allocator's saturation lives in actuators.yaml)
joint_velocity: 2.0             # URDF velocity limit [rad/s]
# Joint axes alternate roll (z) / pitch (y), as in a 7-DoF light-weight arm.
links:
  - {name: link1, joint: joint1, axis: z, length: 0.20, mass: 2.71, inertia: [0.023, 0.023, 0.005]}
  - {name: link2, joint: joint2, axis: y, length: 0.20, mass: 2.71, inertia: [0.026, 0.026, 0.052]}
  - {name: link3, joint: joint3, axis: z, length: 0.20, mass: 2.54, inertia: [0.014, 0.014, 0.005]}
  - {name: link4, joint: joint4, axis: y, length: 0.20, mass: 2.50, inertia: [0.028, 0.028, 0.005]}
  - {name: link5, joint: joint5, axis: z, length: 0.19, mass: 1.30, inertia: [0.026, 0.026, 0.026]}
  - {name: link6, joint: joint6, axis: y, length: 0.12, mass: 1.57, inertia: [0.003, 0.003, 0.003]}
  - {name: link7, joint: joint7, axis: z, length: 0.00, mass: 0.20, inertia: [0.003, 0.003, 0.003]}
# Deviation from Table 1: link 2's Iz is 0.053 there, which breaks the triangle inequality
# (Ix + Iy = 0.052 < Iz) -- no rigid body has that inertia, and MuJoCo rejects it. We use
# the closest physical value, 0.052. Each link's CoM sits at mid-length on its +z axis
# (link7: mid-flange, 0.01 m).
