"""MJCF for MuJoCo built from config/robot.urdf and the VSCMG config, without pinocchio.

Used only by the cross-engine test: a free joint at the root, gravity off, no
contacts, the VSCMG rotors welded to the base (their inertia at gamma = 0 added to the
base inertia here with numpy, independently of pinocchio's appendBodyToJoint).
"""
from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np


def _vec(s: str) -> np.ndarray:
    return np.array([float(x) for x in s.split()])


def mjcf_from_urdf(urdf_path, vscmg=None, timestep=1e-3) -> str:
    root = ET.parse(urdf_path).getroot()
    links = {l.get("name"): l for l in root.findall("link")}
    joints = root.findall("joint")
    children = {j.find("parent").get("link"): j for j in joints}
    child_links = {j.find("child").get("link") for j in joints}
    base = next(n for n in links if n not in child_links)

    def inertial(link, extra=None):
        i = link.find("inertial")
        pos = _vec(i.find("origin").get("xyz"))
        mass = float(i.find("mass").get("value"))
        t = i.find("inertia")
        I = np.array([[float(t.get("ixx")), float(t.get("ixy")), float(t.get("ixz"))],
                      [float(t.get("ixy")), float(t.get("iyy")), float(t.get("iyz"))],
                      [float(t.get("ixz")), float(t.get("iyz")), float(t.get("izz"))]])
        if extra is not None:
            I = I + extra
        full = " ".join(repr(float(I[a, b])) for a, b in [(0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)])
        return (f'<inertial pos="{" ".join(repr(float(x)) for x in pos)}" mass="{mass!r}" '
                f'fullinertia="{full}"/>')

    extra = None
    if vscmg is not None:
        extra = np.zeros((3, 3))
        for i in range(vscmg.count):
            R = np.stack([vscmg.s0_b[i], vscmg.t0_b[i], vscmg.g_b[i]], axis=1)
            extra += R @ np.diag(vscmg.wheel_inertia_stg + vscmg.gimbal_inertia_stg) @ R.T

    def body(name, depth):
        out = [inertial(links[name], extra if name == base else None)]
        j = children.get(name)
        if j is not None:
            child = j.find("child").get("link")
            o = j.find("origin")
            if np.any(_vec(o.get("rpy")) != 0.0):
                raise NotImplementedError("joint rpy")
            out.append(f'<body name="{child}" pos="{o.get("xyz")}">')
            out.append(f'  <joint name="{j.get("name")}" type="hinge" axis="{j.find("axis").get("xyz")}"/>')
            out.extend("  " + line for line in body(child, depth + 1))
            out.append("</body>")
        return out

    lines = ['<mujoco model="spacebot_check">',
             f'  <option timestep="{timestep!r}" integrator="RK4" gravity="0 0 0">',
             '    <flag contact="disable" constraint="disable"/>',
             '  </option>',
             '  <worldbody>',
             f'    <body name="{base}" pos="0 0 0">',
             '      <freejoint name="root"/>']
    lines += ["      " + l for l in body(base, 3)]
    lines += ['    </body>', '  </worldbody>', '</mujoco>']
    return "\n".join(lines)
