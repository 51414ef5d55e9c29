"""The validator's report, its tally of claims, and the cell it rebuilds from the document.

See :mod:`dualarm_cli.check` and docs/check.md.
"""


from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh

from ..io.meshes import load_mesh
from ..io.robotfile import SIDES, load_robot_spec
from ..io.scene import fixture_differences, load_scene
from ..params import CheckParams, MeshParams
from ..poses import rotation_angle
from .contact import Rest, resting_contact
from .document import DEFAULT_CONTACT, Document
from .robot import CheckRobot
from .world import Body, World


@dataclass(frozen=True)
class Failure:
    """A claim that does not hold, at ``step`` (index) or ``segment`` (index) or for the whole document."""

    claim: str
    detail: str
    step: int | None = None
    step_name: str | None = None
    segment: int | None = None


@dataclass(frozen=True)
class Report:
    """The outcome of :func:`check_plan`: how many claims were checked, which failed, and notes."""

    checked: int
    failures: tuple[Failure, ...]
    notes: tuple[str, ...] = ()
    used: dict = field(default_factory=dict)
    judged: tuple[str, ...] = ()        # the names of the claims judged, in the order first judged
    clearance: dict | None = None       # per clearance class, the smallest clearance and where (a motion only)
    controller_clearance: dict | None = None    # the same along the controller's interpolation

    @property
    def ok(self) -> bool:
        return not self.failures

    def to_json(self) -> dict:
        return {"status": "valid" if self.ok else "invalid", "checked": self.checked,
                "failures": [{k: v for k, v in vars(f).items() if v is not None or k in ("step", "step_name")}
                             for f in self.failures],
                "notes": list(self.notes), "claims": list(self.judged), **self.used,
                **({"clearance": self.clearance} if self.clearance is not None else {}),
                **({"controller_clearance": self.controller_clearance} if self.controller_clearance is not None
                   else {})}


class Tally:
    """Counts claims and keeps the failures and notes."""

    def __init__(self):
        self.checked = 0
        self.failures: list[Failure] = []
        self.notes: list[str] = []
        self.judged: dict[str, None] = {}
        self.clearance: dict | None = None
        self.controller_clearance: dict | None = None

    def claim(self, ok: bool, claim: str, detail: str, **at) -> bool:
        self.checked += 1
        self.judged.setdefault(claim)
        if not ok:
            self.failures.append(Failure(claim, detail, **at))
        return bool(ok)


def pose_error(T_a: np.ndarray, T_b: np.ndarray) -> tuple[float, float]:
    """Distance (m) and rotation angle (rad) between two poses."""
    return float(np.linalg.norm(T_a[:3, 3] - T_b[:3, 3])), float(rotation_angle(T_a[:3, :3].T @ T_b[:3, :3]))


class Cell:
    """Everything a check needs, built from the document: robot, world, object, contact parameters."""

    def __init__(self, doc: Document, tally: Tally, scene_file=None, params: CheckParams = CheckParams(),
                 limits: dict | None = None):
        self.doc, self.params, self.tally = doc, params, tally
        self.spec = load_robot_spec(doc.robot["description"])
        self.robot = CheckRobot(self.spec, tuple(Path(p) for p in doc.robot.get("package_dirs", [])))
        self.contact = judged_contact(doc, limits, tally)
        # what the row sweep found at each configuration, by (segment, q's bytes), for the controller's pass: its
        # curve passes through the rows, and a configuration bitwise equal in the same segment gets the same answers
        self.found: dict = {}
        fixtures = doc.fixtures
        if scene_file is not None:
            fixtures = _scene_claim(doc, self.spec, scene_file, tally, params)
        else:
            tally.notes.append("the fixtures are those the document names (give --scene to check them against the "
                               "user's scene)")
        bodies = []
        for fx in fixtures:
            mesh = load_mesh(fx.mesh, fx.scale, f"fixture {fx.name!r} mesh", max_extent=MeshParams().max_environment_extent)
            world_mesh = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
            world_mesh.apply_transform(fx.T_world_fixture)
            bodies.append(Body(fx.name, world_mesh))
        self.object = None
        if doc.is_plan:
            mesh = load_mesh(doc.object_mesh, doc.object_scale, "plan: object.mesh", solid=True)   # its shells joined as the build did
            self.object = Body("object", trimesh.Trimesh(mesh.vertices, mesh.faces, process=False))
            self.com, self.volume = _mass_properties(self.object.mesh)
            corners = trimesh.bounds.corners(self.object.mesh.bounds)
            self.corners = np.hstack([corners, np.ones((8, 1))])
            self.size = float(np.linalg.norm(self.object.mesh.extents))
        self.world = World(self.robot, bodies, self.object)
        self._rests: dict[bytes, Rest] = {}
        self.rest_poses: list[np.ndarray] = []   # where the object rests: start, goal, put-downs (set by the step claims)

    def rest(self, T_world_object: np.ndarray) -> Rest:
        """The object's contact with the fixtures at ``T_world_object`` (cached per pose)."""
        key = np.round(T_world_object, 9).tobytes()
        if key not in self._rests:
            self._rests[key] = resting_contact(self.world, T_world_object, self.contact["band"])
        return self._rests[key]

    def displacement(self, T_a: np.ndarray, T_b: np.ndarray) -> float:
        """The largest distance (m) a corner of the object's bounding box moves between two object poses."""
        return float(np.max(np.linalg.norm((T_a @ self.corners.T - T_b @ self.corners.T)[:3], axis=0)))


def judged_contact(doc: Document, limits: dict | None, tally: Tally) -> dict:
    """The contact parameters a document is judged with: the user's (``limits``: check's --friction,
    --sink-allowance, --band; the defaults for those not given), or the document's own where they are tighter
    (smaller). A plan does not vouch for itself: a note names each of its claims looser than the user's."""
    user = {**DEFAULT_CONTACT, **(limits or {})}
    given = ", ".join(f"--{k.replace('_', '-')} {v:g}" for k, v in (limits or {}).items())
    if not doc.contact_given:
        tally.notes.append("the document has no contact_params; judged with friction {friction:g}, sink allowance "
                           "{sink_allowance:g} m, band {band:g} m".format(**user)
                           + (f" ({given})" if given else " (the defaults)"))
        return user
    for key in DEFAULT_CONTACT:
        if doc.contact[key] > user[key]:
            tally.notes.append(f"the document claims {key} {doc.contact[key]:g}, looser than the {user[key]:g} "
                               f"it is judged with ({'--' + key.replace('_', '-') if key in (limits or {}) else 'the default'}"
                               f"; give --{key.replace('_', '-')} {doc.contact[key]:g} to accept its claim)")
    return {key: min(user[key], doc.contact[key]) for key in DEFAULT_CONTACT}


def _mass_properties(mesh: trimesh.Trimesh) -> tuple[np.ndarray, float]:
    """Centre of mass (3,) and volume (m^3) of a uniform solid: the mesh's own when watertight, else its hull's."""
    solid = mesh if mesh.is_watertight and abs(mesh.volume) > 0 else mesh.convex_hull
    return np.asarray(solid.center_mass, dtype=float), abs(float(solid.volume))


def _scene_claim(doc: Document, spec, scene_file, tally: Tally, params: CheckParams) -> list:
    """``scene``: the document's fixtures are the user's scene's, and its robot the scene's robot."""
    scene = load_scene(scene_file)
    problems = []
    scene_robot = load_robot_spec(scene.robot)
    if scene_robot.path != spec.path:
        problems.append(f"the scene's robot is {scene_robot.path}, the document's {spec.path}")
    problems += fixture_differences(doc.fixtures, scene, params.same_pose, "document")
    tally.claim(not problems, "scene", f"the document's cell differs from {scene.path}: " + "; ".join(problems))
    return list(scene.fixtures)


def description_claim(cell: Cell, tally: Tally) -> None:
    spec, robot = cell.spec, cell.doc.robot
    frames = robot.get("tool_frames", {})
    wrong = [f"{key} {mine} (the document has {robot.get(key)})" for key, mine in
             (("urdf", spec.urdf), ("srdf", spec.srdf), ("name", spec.name)) if str(mine) != str(robot.get(key))]
    wrong += [f"the {s} tool frame {spec.arms[s].tool_frame} (the document has {frames.get(s)})"
              for s in SIDES if spec.arms[s].tool_frame != frames.get(s)]
    dirs = [str(p) for p in spec.package_dirs]
    if "package_dirs" in robot and dirs != [str(p) for p in robot["package_dirs"]]:
        wrong.append(f"package_dirs {dirs} (the document has {robot['package_dirs']})")
    tally.claim(not wrong, "robot_description", f"{spec.path} resolves to " + "; ".join(wrong))
