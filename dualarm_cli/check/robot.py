"""The validator's own robot: pinocchio for the URDF's kinematics, python-fcl for its collision shapes.

Nothing here comes from the planner's robot layer. The collision shapes are read from the
URDF's ``<collision>`` elements (boxes, cylinders, spheres, meshes loaded by trimesh), placed
by pinocchio's forward kinematics of the link frames; the pairs that are checked against each
other are every two shapes on links that move relative to each other (different pinocchio
joints), less the SRDF's ``<disable_collisions>`` pairs, read from the SRDF here.
"""

from __future__ import annotations

import tomllib
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import fcl
import numpy as np
import pinocchio as pin
import trimesh

from ..errors import InputError
from ..io.robotfile import SIDES, RobotSpec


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
        self.shapes, self.geometries = self._collision_shapes(package_dirs)
        disabled = _srdf_disabled_pairs(spec.srdf)
        n = len(self.shapes)
        self.self_pairs = {(i, j) for i in range(n) for j in range(i + 1, n)
                           if self.shapes[i].joint_id != self.shapes[j].joint_id
                           and frozenset((self.shapes[i].link, self.shapes[j].link)) not in disabled}
        self.fingers = {s: {i for i, sh in enumerate(self.shapes) if sh.joint_id in finger_joints[s]} for s in SIDES}
        self.objects = [fcl.CollisionObject(g) for g in self.geometries]
        self.manager = fcl.DynamicAABBTreeCollisionManager()
        self.manager.registerObjects(self.objects)
        self.manager.setup()

    def index(self, joint: str) -> int:
        if not self.model.existJointName(joint):
            raise InputError(f"robot description {self.spec.path}: joint {joint!r} is not in {self.spec.urdf}")
        return self.model.idx_qs[self.model.getJointId(joint)]

    def _frame(self, name: str) -> int:
        if not self.model.existFrame(name):
            raise InputError(f"robot description {self.spec.path}: frame {name!r} is not in {self.spec.urdf}")
        return self.model.getFrameId(name)

    def _acceleration_limits(self) -> np.ndarray | None:
        table = tomllib.loads(self.spec.path.read_text()).get("acceleration_limits")
        if table is None:
            return None
        limits = np.full(len(self.names), np.inf)
        for name, value in table.items():
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0:
                raise InputError(f"robot description {self.spec.path}: [acceleration_limits] {name} = {value!r}; "
                                 "give a positive number (rad/s^2)")
            limits[self.index(name)] = float(value)
        return limits

    def _collision_shapes(self, package_dirs: tuple[Path, ...]) -> tuple[list[Shape], list]:
        try:
            root = ET.parse(self.spec.urdf).getroot()
        except (ET.ParseError, OSError) as exc:
            raise InputError(f"robot URDF {self.spec.urdf}: cannot be parsed ({exc})") from None
        shapes, geometries = [], []
        for link in root.iter("link"):
            name = link.get("name")
            for k, col in enumerate(link.findall("collision")):
                geometry = self._geometry(col.find("geometry"), package_dirs, f"link {name!r}")
                if geometry is None:
                    continue
                frame = self._frame(name)
                shapes.append(Shape(f"{name}/{k}", name, frame, self.model.frames[frame].parentJoint,
                                    _origin(col.find("origin"))))
                geometries.append(geometry)
        return shapes, geometries

    def _geometry(self, node, package_dirs: tuple[Path, ...], where: str):
        if node is None or not len(node):
            return None
        g = node[0]
        numbers = lambda key: [float(v) for v in g.get(key, "").split()]  # noqa: E731
        if g.tag == "box":
            return fcl.Box(*numbers("size"))
        if g.tag == "cylinder":
            return fcl.Cylinder(float(g.get("radius")), float(g.get("length")))
        if g.tag == "sphere":
            return fcl.Sphere(float(g.get("radius")))
        if g.tag == "mesh":
            path = _resolve_uri(g.get("filename", ""), self.spec.urdf, package_dirs, where)
            mesh = trimesh.load(path, force="mesh")
            scale = numbers("scale") or [1.0, 1.0, 1.0]
            return fcl_mesh(np.asarray(mesh.vertices) * np.asarray(scale), mesh.faces)
        raise InputError(f"robot URDF {self.spec.urdf}: {where} has a collision <{g.tag}>, which the checker cannot read")

    def frames(self, q: np.ndarray) -> None:
        """Forward kinematics of every frame at configuration ``q`` (nq,)."""
        pin.framesForwardKinematics(self.model, self.data, np.asarray(q, dtype=float))

    def tool_pose(self, side: str) -> np.ndarray:
        """``T_world_tool`` (4, 4) of ``side`` after :meth:`frames`."""
        return self.data.oMf[self.tool_frame[side]].homogeneous.copy()

    def place_shapes(self) -> None:
        """Move the fcl objects to the poses of the last :meth:`frames` call and refit the broad phase.

        ``at_translation`` then maps each object's translation (bytes) to the shapes placed there,
        so that a broad-phase callback knows a pair before it runs the narrow phase.
        """
        self.at_translation: dict[bytes, tuple[int, ...]] = {}
        for i, (shape, obj) in enumerate(zip(self.shapes, self.objects)):
            T = self.data.oMf[shape.frame_id].homogeneous @ shape.T_link_shape
            obj.setTransform(fcl_transform(T))
            key = obj.getTranslation().tobytes()
            self.at_translation[key] = self.at_translation.get(key, ()) + (i,)
        self.manager.update()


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
