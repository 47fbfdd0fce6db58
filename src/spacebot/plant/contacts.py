"""External contacts of a scenario: applied forces and penalty obstacles.

Obstacle distances come from coal through pinocchio's GeometryModel (the URDF collision
geometry: the base box and the link cylinders). On penetration depth ``delta > 0`` the
robot receives the frictionless normal force ``-max(0, k delta + c delta_dot) n`` at its
witness point, with ``n`` the unit normal from robot to obstacle and ``delta_dot`` the
witness point's velocity relative to the obstacle's along it.

A moving obstacle (scenario ``velocity``, beyond the contract) translates: its centre is
``p0 + v (t - t0)`` between contacts. One without ``mass`` keeps ``v`` (infinitely
heavy). A free-flying sphere (``mass`` m) takes the opposite force, held over the
plant step as the robot's is (the force is evaluated at each step's start and held
through RK4's stages): ``v += F h / m``, ``p0 = p(t) + v h + F h^2 / (2 m)`` exactly for
that held force, so the robot's and its linear momentum add up to a constant, and
their angular momentum too, a sphere's normal force passing through its centre: to
~1e-7 of the impulse exchanged at the 1 ms step, an error of first order in the step
(it halves with it; the robot's share is held in its link's frame, which turns a
little over the step), test_plant_physics.py.
"""
from __future__ import annotations

from dataclasses import dataclass

import coal
import numpy as np
import pinocchio as pin

from ..model.robot import RobotModel, cross, norm
from ..scenario import Scenario
from .tick_kernel import closing_speed_bound


@dataclass
class ContactSample:
    """One active contact at one instant (truth)."""

    link: str
    point_link: np.ndarray    # [m], link frame
    point_world: np.ndarray   # [m], T
    force_world: np.ndarray   # [N], T


def _reach_bounds(model: pin.Model, root: int, geom: pin.GeometryModel, gids) -> tuple[float, np.ndarray, np.ndarray]:
    """The lever arms of ContactModel.point_speed_bound, valid in any configuration:
    (reach [m]: no point of the geometries ``gids`` is farther than this from the origin
    of the base joint ``root``; the v indices of the joints j that move some of them, and
    their lever arms R_j [m]: no such point is farther from joint j's origin, on its axis).
    A point of geometry g on joint k is at most sum |offset_m| (the joint placements'
    translations on the way from j down to k) + |g's AABB centre in k's frame| + g's AABB
    radius from joint j's origin, however the joints between turn (the triangle
    inequality along the chain; coal fills aabb_center / aabb_radius in
    computeLocalAABB, which returns nothing). Per joint rather than the whole robot's
    reach times every joint's rate, since a wrist joint swings only the links beyond it:
    in the 12 s collision_handling run the bound is ~4.6x tighter while the arm moves,
    and the plant evaluates the obstacle's distances 485 times instead of 905
    (Plant.skip_margin's 4 mm in hand), with the same states bit for bit
    (test_plant_physics.py)."""
    size = {}           # joint k -> the largest size of a geometry on it [m]
    for gid in gids:
        go = geom.geometryObjects[gid]
        go.geometry.computeLocalAABB()
        s = float(np.linalg.norm(go.placement.act(np.asarray(go.geometry.aabb_center)))) + float(go.geometry.aabb_radius)
        size[go.parentJoint] = max(size.get(go.parentJoint, 0.0), s)
    lever = np.zeros(model.njoints)    # R_j, by joint id (0 for a joint that moves no geometry)
    for k, s in size.items():
        j, path = k, 0.0
        while j > 0:                   # joint k's origin and its ancestors', up to the base's
            lever[j] = max(lever[j], path + s)
            path += float(np.linalg.norm(model.jointPlacements[j].translation))
            j = model.parents[j]
    idx, arms = [], []
    for j in range(1, model.njoints):
        if j == root or lever[j] == 0.0:
            continue
        jm = model.joints[j]
        if jm.nv != 1 or not jm.shortname().startswith("JointModelR"):
            raise ValueError(f"contact speed bound: joint {model.names[j]} ({jm.shortname()}) moves collision "
                             "geometry; only revolute joints are bounded")
        idx.append(jm.idx_v)
        arms.append(lever[j])
    return float(lever[root]), np.array(idx, np.int64), np.array(arms, float)


class ContactModel:
    """Evaluates the scenario's contacts; wrenches go to pinocchio's fext (local frames)."""

    def __init__(self, robot: RobotModel, scenario: Scenario):
        self.robot = robot
        self.applied = scenario.applied_forces
        self.obstacles = scenario.obstacles
        self._geom = None
        n_ob = len(self.obstacles)
        # the obstacles' motion (plant state): centre p0 + v (t - t0) [m, m/s, s], in T
        self.obstacle_p0 = np.array([ob.center for ob in self.obstacles], float).reshape(n_ob, 3)
        self.obstacle_v = np.array([ob.velocity for ob in self.obstacles], float).reshape(n_ob, 3)
        self.obstacle_t0 = np.zeros(n_ob)
        self._moving = [k for k, ob in enumerate(self.obstacles) if ob.moves]
        self._free = [k for k, ob in enumerate(self.obstacles) if ob.mass is not None]
        self._obstacle_gid = []
        if self.obstacles:
            g = robot.geom.copy()
            robot_geoms = list(range(g.ngeoms))
            self._geom_link = {}
            for gid in robot_geoms:
                go = g.geometryObjects[gid]
                self._geom_link[gid] = robot.model.frames[go.parentFrame].name
            self._pair_info = []
            for k, ob in enumerate(self.obstacles):
                shape = coal.Sphere(ob.radius) if ob.shape == "sphere" else coal.Box(*ob.size)
                oid = g.addGeometryObject(pin.GeometryObject(
                    f"obstacle_{k}", 0, pin.SE3(np.eye(3), ob.center), shape))
                self._obstacle_gid.append(oid)
                for gid in robot_geoms:
                    g.addCollisionPair(pin.CollisionPair(gid, oid))
                    self._pair_info.append((gid, k))
            self._geom = g
            self._gdata = g.createData()
            self.reach, self._bound_v_idx, self._bound_reach = _reach_bounds(robot.model, robot.base_joint, g, robot_geoms)
        else:
            self.reach, self._bound_v_idx, self._bound_reach = 0.0, np.zeros(0, np.int64), np.zeros(0)
        self.min_distance = np.inf     # least robot-obstacle distance at the last evaluation [m]

    @property
    def has_any(self) -> bool:
        return bool(self.applied) or bool(self.obstacles)

    def applied_active(self, t: float) -> bool:
        """Whether an applied force of the scenario acts at time t [s]."""
        return any(c.active(t) for c in self.applied)

    def applied_active_in_steps(self, t0_ns: int, step_ns: int, n: int) -> bool:
        """Whether an applied force of the scenario acts at the start of one of the ``n``
        plant steps of ``step_ns`` [ns] from ``t0_ns`` [ns] (as the steps evaluate it)."""
        return bool(self.applied) and any(self.applied_active((t0_ns + i * step_ns) * 1e-9) for i in range(n))

    def obstacle_center(self, k: int, t: float) -> np.ndarray:
        """Obstacle k's centre in T at time t [s] (the last contact step's start or later) [m]."""
        return self.obstacle_p0[k] + self.obstacle_v[k] * (t - self.obstacle_t0[k])

    def obstacle_speed_bound(self) -> float:
        """The fastest obstacle's speed [m/s]: it holds until a contact acts on one (an
        evaluation with obstacles)."""
        return float(np.sqrt((self.obstacle_v ** 2).sum(axis=1).max())) if self._moving else 0.0

    def point_speed_bound(self, v: np.ndarray) -> float:
        """Upper bound [m/s] on the speed in T of any point of the robot's collision
        geometry: |v_b| + |omega_b| reach + sum_j |qdot_j| R_j over the revolute joints j
        that move some of it (:func:`_reach_bounds`: a point's velocity is v_b + omega_b x
        r_b + sum_j qdot_j a_j x r_j, with r_b, r_j its offsets from the base's and joint
        j's origins and |a_j| = 1)."""
        return float(norm(v[0:3]) + norm(v[3:6]) * self.reach + (np.abs(v[self._bound_v_idx]) * self._bound_reach).sum())

    def closing_speed_bound(self, v: np.ndarray) -> float:
        """``2 point_speed_bound(v) + obstacle_speed_bound()`` [m/s], the most any robot
        point can close on an obstacle, in one compiled call (plant/tick_kernel.py: the
        same value)."""
        return closing_speed_bound(v, self._bound_v_idx, self._bound_reach, self.reach, self.obstacle_v,
                                   bool(self._moving))

    def _distances(self, t: float, data: pin.Data) -> None:
        """Every robot geometry's distance to every obstacle at time t [s] into
        ``self._gdata.distanceResults`` (pairs in ``_pair_info`` order) and
        ``min_distance``; ``data`` must hold forwardKinematics(q)."""
        pin.updateGeometryPlacements(self.robot.model, data, self._geom, self._gdata)
        for k in self._moving:
            self._gdata.oMg[self._obstacle_gid[k]].translation = self.obstacle_center(k, t)
        pin.computeDistances(self._geom, self._gdata)
        self.min_distance = min(r.min_distance for r in self._gdata.distanceResults)

    def link_clearances(self, t: float, data: pin.Data) -> dict[str, float]:
        """Each link's least distance to the obstacles at time t [s] [m] (negative: it
        penetrates one), the obstacles where their motion so far puts them; ``data``
        must hold forwardKinematics(q). No force and no change of state: the sweeps
        check a drawn obstacle's path with it (runner/reaction_sweep.py)."""
        if self._geom is None:
            return {}
        self._distances(t, data)
        out: dict[str, float] = {}
        for r, (gid, _) in zip(self._gdata.distanceResults, self._pair_info):
            link = self._geom_link[gid]
            out[link] = min(out.get(link, np.inf), float(r.min_distance))
        return out

    def evaluate(self, t: float, q: np.ndarray, v: np.ndarray, data: pin.Data,
                 fext: np.ndarray, h: float, obstacles: bool = True) -> list[ContactSample]:
        """Add the contact wrenches at time t to ``fext`` ((njoints, 6): [f, m] per joint,
        in its frame), the forces the caller holds for the step of h [s] from t.

        ``data`` must hold forwardKinematics(q, v). Returns the active contacts.
        ``obstacles=False`` skips the obstacle distances (the caller has shown that no
        obstacle can be reached; ``min_distance`` keeps its last value). A free-flying
        obstacle pushed takes the opposite force over that step (module docstring).
        """
        out: list[ContactSample] = []
        for c in self.applied:
            if not c.active(t):
                continue
            jid = self.robot.link_joint[c.link]
            oMi = data.oMi[jid]
            f_local = c.force if c.frame == "link" else oMi.rotation.T @ c.force
            fext[jid, 0:3] += f_local
            fext[jid, 3:6] += cross(c.point, f_local)
            out.append(ContactSample(c.link, c.point.copy(), oMi.act(c.point),
                                     oMi.rotation @ f_local))
        if self._geom is not None and obstacles:
            self._distances(t, data)
            f_obstacle = np.zeros((len(self.obstacles), 3)) if self._free else None
            for r, (gid, k) in zip(self._gdata.distanceResults, self._pair_info):
                if r.min_distance >= 0.0:
                    continue
                ob = self.obstacles[k]
                link = self._geom_link[gid]
                jid = self.robot.link_joint.get(link, self._geom.geometryObjects[gid].parentJoint)
                oMi = data.oMi[jid]
                p_w = np.array(r.getNearestPoint1())
                n = np.array(r.normal)
                nn = np.linalg.norm(n)
                if nn < 1e-12:
                    continue
                n /= nn
                r_local = oMi.actInv(p_w)
                vj = data.v[jid]
                v_point_w = oMi.rotation @ (vj.linear + cross(vj.angular, r_local))
                depth = -r.min_distance
                mag = ob.stiffness * depth + ob.damping * float((v_point_w - self.obstacle_v[k]) @ n)
                if mag <= 0.0:
                    continue
                F_w = -mag * n
                if f_obstacle is not None:
                    f_obstacle[k] -= F_w
                f_local = oMi.rotation.T @ F_w
                fext[jid, 0:3] += f_local
                fext[jid, 3:6] += cross(r_local, f_local)
                out.append(ContactSample(link, r_local, p_w, F_w))
            if f_obstacle is not None:
                for k in self._free:
                    if f_obstacle[k].any():
                        a = f_obstacle[k] / self.obstacles[k].mass         # [m/s^2], held over h
                        self.obstacle_p0[k] = self.obstacle_center(k, t) + (self.obstacle_v[k] + 0.5 * a * h) * h
                        self.obstacle_v[k] = self.obstacle_v[k] + a * h
                        self.obstacle_t0[k] = t + h
        return out
