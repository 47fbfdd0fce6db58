# Robot model used by every node (ROS 2 params file; the cores read the same file).
/**:
  ros__parameters:
    robot:
      urdf: robot.urdf              # relative to this file's directory
      base_link: base_link
      arm_joints: [joint1, joint2, joint3, joint4, joint5, joint6, joint7]
      contact_links: [base_link, link1, link2, link3, link4, link5, link6, link7]
      ee_link: link7
      ee_offset: [0.0, 0.0, 0.02]   # end-effector point in ee_link (flange face) [m]
