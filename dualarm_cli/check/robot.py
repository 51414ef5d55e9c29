"""The validator's own robot: pinocchio for the URDF's kinematics, python-fcl for its collision shapes.

Nothing here comes from the planner's robot layer. The collision shapes are read from the
URDF's ``<collision>`` elements (boxes, cylinders, spheres, meshes loaded by trimesh), placed
by pinocchio's forward kinematics of the link frames; the pairs that are checked against each
other are every two shapes on links that move relative to each other (different pinocchio
joints), less the SRDF's ``<disable_collisions>`` pairs, read from the SRDF here.

For the continuous guarantee (:mod:`.clearance`) each shape also gets a box in its own frame
(the screen of the distance queries) and its *reach*: for every joint, an upper bound on the
distance from that joint's axis of any point of the shape, in every configuration (the lengths
of the joint placements down the chain plus the shape's farthest point from its own joint), so
that on a straight joint-space move no point of the shape travels more than
``reach @ |dq|``.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import fcl
import numpy as np
import pinocchio as pin
import trimesh

from ..errors import InputError
from ..io.robotfile import SIDES, RobotSpec
from ..io.tomlfile import read_toml_file


@dataclass(frozen=True)
class Shape:
    """One collision shape of the robot: ``name`` (``link/index``), its ``link``, ``T_link_shape`` (4, 4)."""

    name: str
    link: str
    frame_id: int
    joint_id: int
    T_link_shape: np.ndarray


def fcl_mesh(vertices: np.ndarray, faces: np.ndarray) -> fcl.BVHModel:
    """A python-fcl triangle mesh (BVH) of ``vertices`` (V, 3) and ``faces`` (F, 3)."""
    model = fcl.BVHModel()
    model.beginModel(len(vertices), len(faces))
    model.addSubModel(np.asarray(vertices, dtype=float), np.asarray(faces, dtype=np.int32))
    model.endModel()
    return model


def fcl_transform(T: np.ndarray) -> fcl.Transform:
    return fcl.Transform(np.asarray(T[:3, :3], dtype=float), np.asarray(T[:3, 3], dtype=float))


class CheckRobot:
    """Kinematics, limits and python-fcl collision objects of the robot a plan names.

    ``names`` are the non-fixed joints in configuration order; ``lower``, ``upper`` (rad or m)
    and ``velocity`` (rad/s or m/s) their URDF limits; ``acceleration`` (rad/s^2) from the
    description's ``[acceleration_limits]`` table, or None when it has none.
    """

    def __init__(self, spec: RobotSpec, package_dirs: tuple[Path, ...]):
        self.spec = spec
        try:
            self.model = pin.buildModelFromUrdf(str(spec.urdf))
        except (RuntimeError, ValueError) as exc:
            raise InputError(f"robot URDF {spec.urdf}: cannot be read ({exc})") from None
        self.data = self.model.createData()
        bad = [self.model.names[j] for j in range(1, self.model.njoints) if self.model.nqs[j] != 1]
        if bad:
            raise InputError(f"robot URDF {spec.urdf}: joints {bad} have several coordinates; only revolute and "
                             "prismatic joints are supported")
        self.names = [self.model.names[j] for j in range(1, self.model.njoints)]
        self.lower = self.model.lowerPositionLimit.copy()
        self.upper = self.model.upperPositionLimit.copy()
        self.velocity = np.where(self.model.velocityLimit > 0, self.model.velocityLimit, np.inf)  # 0: none given
        self.acceleration = self._acceleration_limits()
        self.home = pin.neutral(self.model)
        for name, value in spec.home.items():
            self.home[self.index(name)] = value
        self.tool_frame = {s: self._frame(spec.arms[s].tool_frame) for s in SIDES}
        self.finger_index = {s: np.array([self.index(n) for n in spec.arms[s].gripper.finger_joints]) for s in SIDES}
        finger_joints = {s: {self.model.getJointId(n) for n in spec.arms[s].gripper.finger_joints} for s in SIDES}
        self.shapes, self.geometries, points = self._collision_shapes(package_dirs)
        disabled = _srdf_disabled_pairs(spec.srdf)
        n = len(self.shapes)
        self.self_pairs = {(i, j) for i in range(n) for j in range(i + 1, n)
                           if self.shapes[i].joint_id != self.shapes[j].joint_id
                           and frozenset((self.shapes[i].link, self.shapes[j].link)) not in disabled}
        self.fingers = {s: {i for i, sh in enumerate(self.shapes) if sh.joint_id in finger_joints[s]} for s in SIDES}
        self.side_of = [next((s for s in SIDES if sh.joint_id in self._subtree(spec.arms[s].joints[0])), None)
                        for sh in self.shapes]
        self.hand = {s: {i for i, sh in enumerate(self.shapes) if sh.joint_id == self.model.getJointId(
            spec.arms[s].joints[-1])} for s in SIDES}        # the last arm link and what is fixed to it
        self.gripper = {s: self.hand[s] | self.fingers[s] for s in SIDES}
        self.box_center = np.array([(lo + hi) / 2 for lo, hi in (_extent(p) for p in points)]).reshape(-1, 3)
        self.box_half = np.array([(hi - lo) / 2 for lo, hi in (_extent(p) for p in points)]).reshape(-1, 3)
        self.reach = np.array([self.carried_reach(sh.frame_id, sh.T_link_shape, p)
                               for sh, p in zip(self.shapes, points)]).reshape(-1, self.model.nq)
        revolute = [j for j in range(1, self.model.njoints) if self.reach_is_revolute(j)]
        self._revolute = [int(j) for j in revolute]
        self.revolute_q = np.array([self.model.idx_qs[j] for j in revolute], dtype=int)
        pin.forwardKinematics(self.model, self.data, pin.neutral(self.model))
        self._axis = np.array([np.asarray(self.data.joints[j].S)[3:6].ravel() for j in revolute]).reshape(-1, 3)
        # below[j, k]: joint coordinate k is strictly below coordinate j in the tree
        self.below = np.zeros((self.model.nq, self.model.nq), bool)
        for k in range(1, self.model.njoints):
            for j in self._ancestors(k)[1:]:
                self.below[self.model.idx_qs[j], self.model.idx_qs[k]] = True
        self._shape_frames = [sh.frame_id for sh in self.shapes]
        self._T_link_shape = np.array([sh.T_link_shape for sh in self.shapes]).reshape(-1, 4, 4)
        self.pair_a, self.pair_b = np.array(sorted(self.self_pairs), dtype=int).reshape(-1, 2).T
        self.objects = [fcl.CollisionObject(g) for g in self.geometries]
        self._q: np.ndarray | None = None          # the configuration of the last frames() call
        self._posed = False                         # T_world_shape and the boxes are those of _q
        self._placed = np.zeros(len(self.shapes), bool)   # the fcl objects moved to T_world_shape

    def index(self, joint: str) -> int:
        if not self.model.existJointName(joint):
            raise InputError(f"robot description {self.spec.path}: joint {joint!r} is not in {self.spec.urdf}")
        return self.model.idx_qs[self.model.getJointId(joint)]

    def _frame(self, name: str) -> int:
        if not self.model.existFrame(name):
            raise InputError(f"robot description {self.spec.path}: frame {name!r} is not in {self.spec.urdf}")
        return self.model.getFrameId(name)

    def _acceleration_limits(self) -> np.ndarray | None:
        table = read_toml_file(self.spec.path, "robot description")[0].get("acceleration_limits")
        if table is None:
            return None
        limits = np.full(len(self.names), np.inf)
        for name, value in table.items():
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0:
                raise InputError(f"robot description {self.spec.path}: [acceleration_limits] {name} = {value!r}; "
                                 "give a positive number (rad/s^2)")
            limits[self.index(name)] = float(value)
        return limits

    def _subtree(self, joint: str) -> set[int]:
        """The pinocchio joint ids of ``joint`` and every joint below it."""
        top = self.model.getJointId(joint)
        return {j for j in range(1, self.model.njoints) if top in self._ancestors(j)}

    def _ancestors(self, j: int) -> list[int]:
        """Joint ``j`` and its ancestors up to the universe (excluded), from ``j`` upwards."""
        out = []
        while j > 0:
            out.append(j)
            j = self.model.parents[j]
        return out

    def carried_reach(self, frame_id: int, T_frame_body: np.ndarray, points: np.ndarray) -> np.ndarray:
        """(nq,) for a rigid body at ``T_frame_body`` in frame ``frame_id`` with ``points`` (P, 3) (its vertices, or
        corners bounding it): per joint coordinate, an upper bound on how far a point of the body moves per unit of
        that coordinate, in any configuration: 1 for a prismatic joint carrying it, for a revolute one the distance
        from the joint's origin to the body's farthest point (the lengths of the joint placements down to the
        body's joint, then its points in that joint's frame), 0 for a joint that does not carry it."""
        frame = self.model.frames[frame_id]
        T_joint_body = frame.placement.homogeneous @ T_frame_body
        local = np.asarray(points, dtype=float) @ T_joint_body[:3, :3].T + T_joint_body[:3, 3]
        farthest = float(np.max(np.linalg.norm(local, axis=1))) if len(local) else 0.0
        reach = np.zeros(self.model.nq)
        below = 0.0                          # the lengths of the placements between a joint and the body's joint
        for j in self._ancestors(frame.parentJoint):
            reach[self.model.idx_qs[j]] = below + farthest if self.reach_is_revolute(j) else 1.0
            below += float(np.linalg.norm(self.model.jointPlacements[j].translation))
        return reach

    def reach_is_revolute(self, j: int) -> bool:
        return not self.model.joints[j].shortname().startswith(("JointModelP", "JointModelPrismatic"))

    def axis_distances(self, corners: np.ndarray) -> np.ndarray:
        """(B, nq): for bodies given by the world corners (B, 8, 3) of their boxes, after :meth:`frames`, the largest
        distance of a corner from each revolute joint's axis (a box's farthest point from a line is a corner); 0 in the
        columns of prismatic joints."""
        T_world_joint = np.array([self.data.oMi[j].homogeneous for j in self._revolute])
        origins = T_world_joint[:, :3, 3]
        axes = np.einsum("jik,jk->ji", T_world_joint[:, :3, :3], self._axis)
        rel = corners[:, :, None, :] - origins[None, None]                      # (B, 8, J, 3)
        along = np.einsum("bcjk,jk->bcj", rel, axes)
        off = np.sqrt(np.maximum(np.einsum("bcjk,bcjk->bcj", rel, rel) - along ** 2, 0.0))
        out = np.zeros((len(corners), self.model.nq))
        out[:, self.revolute_q] = off.max(axis=1)
        return out

    def _collision_shapes(self, package_dirs: tuple[Path, ...]) -> tuple[list[Shape], list, list]:
        try:
            root = ET.parse(self.spec.urdf).getroot()
        except (ET.ParseError, OSError) as exc:
            raise InputError(f"robot URDF {self.spec.urdf}: cannot be parsed ({exc})") from None
        shapes, geometries, points = [], [], []
        for link in root.iter("link"):
            name = link.get("name")
            for k, col in enumerate(link.findall("collision")):
                made = self._geometry(col.find("geometry"), package_dirs, f"link {name!r}")
                if made is None:
                    continue
                frame = self._frame(name)
                shapes.append(Shape(f"{name}/{k}", name, frame, self.model.frames[frame].parentJoint,
                                    _origin(col.find("origin"))))
                geometries.append(made[0])
                points.append(made[1])
        return shapes, geometries, points

    def _geometry(self, node, package_dirs: tuple[Path, ...], where: str):
        """The fcl geometry of a URDF ``<geometry>`` and points (P, 3) whose bounding box and farthest point bound it
        (a primitive's box corners, a mesh's vertices); None for an empty one."""
        if node is None or not len(node):
            return None
        g = node[0]
        numbers = lambda key: [float(v) for v in g.get(key, "").split()]  # noqa: E731
        corners = lambda half: np.array(np.meshgrid(*[[-h, h] for h in half])).reshape(3, -1).T  # noqa: E731
        if g.tag == "box":
            return fcl.Box(*numbers("size")), corners(np.array(numbers("size")) / 2)
        if g.tag == "cylinder":
            r, length = float(g.get("radius")), float(g.get("length"))
            return fcl.Cylinder(r, length), corners([r, r, length / 2])
        if g.tag == "sphere":
            r = float(g.get("radius"))
            return fcl.Sphere(r), corners([r, r, r])
        if g.tag == "mesh":
            path = _resolve_uri(g.get("filename", ""), self.spec.urdf, package_dirs, where)
            mesh = trimesh.load(path, force="mesh")
            scale = numbers("scale") or [1.0, 1.0, 1.0]
            vertices = np.asarray(mesh.vertices) * np.asarray(scale)
            return fcl_mesh(vertices, mesh.faces), vertices
        raise InputError(f"robot URDF {self.spec.urdf}: {where} has a collision <{g.tag}>, which the checker cannot read")

    def frames(self, q: np.ndarray) -> None:
        """Forward kinematics of every frame at configuration ``q`` (nq,); nothing is done again for the configuration
        of the last call (the row sweep, its clearance and the collision claims share one)."""
        q = np.asarray(q, dtype=float)
        if self._q is not None and np.array_equal(q, self._q):
            return
        pin.framesForwardKinematics(self.model, self.data, q)
        self._q, self._posed = q.copy(), False

    def tool_pose(self, side: str) -> np.ndarray:
        """``T_world_tool`` (4, 4) of ``side`` after :meth:`frames`."""
        return self.data.oMf[self.tool_frame[side]].homogeneous.copy()

    def shape_poses(self) -> np.ndarray:
        """``T_world_shape`` (S, 4, 4) of every shape after :meth:`frames`, and :attr:`box_world` (the centres and
        half sizes (S, 3) of axis-aligned world boxes around them: each shape's box in its own frame turned into the
        world, ``|R| @ half``), without moving the fcl objects (:meth:`place_shape` moves those that are queried)."""
        if self._posed:
            return self.T_world_shape
        T_world_frame = np.array([self.data.oMf[f].homogeneous for f in self._shape_frames])
        self.T_world_shape = T = np.einsum("nij,njk->nik", T_world_frame, self._T_link_shape)
        R = T[:, :3, :3]
        self.box_world = (np.einsum("nij,nj->ni", R, self.box_center) + T[:, :3, 3],
                          np.einsum("nij,nj->ni", np.abs(R), self.box_half))
        self._placed[:] = False
        self._posed = True
        return T

    def place_shape(self, i: int) -> fcl.CollisionObject:
        """Shape ``i``'s fcl object, moved to its pose in :attr:`T_world_shape` (once per configuration)."""
        if not self._placed[i]:
            self.objects[i].setTransform(fcl_transform(self.T_world_shape[i]))
            self._placed[i] = True
        return self.objects[i]


def _extent(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    return (points.min(axis=0), points.max(axis=0)) if len(points) else (np.zeros(3), np.zeros(3))


def _origin(node) -> np.ndarray:
    T = np.eye(4)
    if node is not None:
        xyz = [float(v) for v in node.get("xyz", "0 0 0").split()]
        rpy = [float(v) for v in node.get("rpy", "0 0 0").split()]
        T[:3, :3] = pin.rpy.rpyToMatrix(*rpy)
        T[:3, 3] = xyz
    return T


def _resolve_uri(uri: str, urdf: Path, package_dirs: tuple[Path, ...], where: str) -> Path:
    if uri.startswith("package://"):
        rest = uri[len("package://"):]
        for folder in package_dirs:
            if (folder / rest).is_file():
                return folder / rest
        raise InputError(f"robot URDF {urdf}: {where}: mesh {uri} is in none of the package_dirs "
                         f"{[str(p) for p in package_dirs]}")
    path = Path(uri[len("file://"):] if uri.startswith("file://") else uri)
    path = path if path.is_absolute() else urdf.parent / path
    if not path.is_file():
        raise InputError(f"robot URDF {urdf}: {where}: mesh {uri} resolves to {path}, which is not a file")
    return path


def _srdf_disabled_pairs(srdf: Path) -> set[frozenset]:
    try:
        root = ET.parse(srdf).getroot()
    except (ET.ParseError, OSError) as exc:
        raise InputError(f"robot SRDF {srdf}: cannot be parsed ({exc})") from None
    return {frozenset((d.get("link1"), d.get("link2"))) for d in root.iter("disable_collisions")}
