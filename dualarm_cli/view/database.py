"""The database form of ``dualarm view``: an object database's planar clusters coloured by a tag (Contacting or
Convexity), each hand's grasps as gripper outlines (best first), and the regrasp set DP: its handover poses around
the robot, one of them shown with the part and both arms at a reachable pair of grasps free of each other.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import viser

from ..db.hdf5 import read_database
from ..errors import InputError
from ..io.robotfile import SIDES, load_robot_spec
from ..io.scene import load_scene
from ..io.meshes import load_mesh
from ..params import MeshParams, RenderParams, ViewParams
from ..render.robot_meshes import RobotMeshes
from ..render.scene import GRASP_RGB, cluster_colours, fixture_parts, gripper_outlines
from .stage import GEOMETRIES, RobotNodes, add_fixtures, place, rgb255, wxyz

CONVEXITY_RGB = {1: (0.85, 0.25, 0.15), 0: (0.30, 0.70, 0.30), -1: (0.20, 0.35, 0.85)}
CONVEXITY_WORDS = {1: "convex", 0: "flat", -1: "concave"}
TAGS = ("Contacting", "Convexity")


def segments_of(polyline: np.ndarray) -> np.ndarray:
    """A NaN-broken polyline (P, 3) as line segments (S, 2, 3): each pair of consecutive finite points."""
    a, b = polyline[:-1], polyline[1:]
    keep = np.isfinite(a).all(axis=1) & np.isfinite(b).all(axis=1)
    return np.stack([a[keep], b[keep]], axis=1).astype(np.float32)


class DatabaseView:
    """An object database (``path``) on ``server``; the robot the database was built for (or ``scene``'s, with its
    fixtures) in ``geometry`` for the handover poses."""

    def __init__(self, server: viser.ViserServer, path: Path, scene=None, geometry: str = "collision",
                 params: ViewParams = ViewParams()):
        self.server, self.params = server, params
        self.db = db = read_database(path, kind=None, what="DB")
        if db.grasps is None or db.regrasp is None:
            raise InputError(f"DB {db.path}: an {db.kind} database; dualarm view shows object databases "
                             "(clusters, grasps, handover poses); `dualarm show` draws an environment's clusters")
        spec = load_robot_spec(db.attrs["robot_path"]) if scene is None else load_robot_spec(load_scene(scene).robot)
        self.spec = spec
        robots = {g: RobotMeshes(spec.urdf, spec.package_dirs, g, f"robot {spec.path}") for g in GEOMETRIES}
        self.robot = RobotNodes(server, robots, geometry)
        if scene is not None:
            fixtures = load_scene(scene).fixtures
            meshes = [load_mesh(f.mesh, f.scale, f"scene fixture {f.name!r} mesh",
                                max_extent=MeshParams().max_environment_extent) for f in fixtures]
            add_fixtures(server, fixture_parts(fixtures, [(m.vertices, m.faces) for m in meshes]))
        centre = db.regrasp.T_world_object[:, :3, 3].mean(axis=0)       # the camera on the handover poses
        server.initial_camera.look_at = tuple(centre)
        server.initial_camera.position = tuple(centre + np.array([0.55, -0.45, 0.3]))
        self.part = server.scene.add_frame("/part", show_axes=False)
        self._clusters()
        self._gui()
        self.recolour()
        self.draw_grasps()
        self.show_pose(0)

    def _clusters(self) -> None:
        """One mesh node per cluster under ``/part/clusters`` and a label at each centroid."""
        clusters, mesh = self.db.clusters, self.db.mesh
        self.cluster_nodes, self.cluster_labels = [], []
        for c in range(clusters.count):
            faces = mesh.faces[clusters.face_cluster == c]
            used, local = np.unique(faces, return_inverse=True)
            self.cluster_nodes.append(self.server.scene.add_mesh_simple(
                f"/part/clusters/{c}", mesh.vertices[used].astype(np.float32), local.reshape(-1, 3).astype(np.uint32)))
            words = f"{c}: {CONVEXITY_WORDS[int(clusters.convexity[c])]}" + (
                ", Contacting" if clusters.contacting[c] else "")
            self.cluster_labels.append(self.server.scene.add_label(f"/part/labels/{c}", words,
                                                                   position=clusters.centroid[c]))
        self.grasp_nodes = {}
        self.dp_axes = self.server.scene.add_batched_axes(
            "/dp/poses", np.array([wxyz(T) for T in self.db.regrasp.T_world_object]),
            self.db.regrasp.T_world_object[:, :3, 3], axes_length=0.02, axes_radius=0.001)
        self.pair_nodes = {s: self.server.scene.add_line_segments(f"/dp/pair/{s}", np.zeros((1, 2, 3), np.float32),
                                                                  rgb255(GRASP_RGB[s]), thickness=3,
                                                                  thickness_units="screen") for s in SIDES}

    def _gui(self) -> None:
        gui, db = self.server.gui, self.db
        name = db.attrs.get("mesh_path", str(db.path)).rsplit("/", 1)[-1]
        gui.add_markdown(f"**{name}**: {db.clusters.count} clusters, "
                         + ", ".join(f"{db.grasps[s].count} {s} grasps" for s in SIDES)
                         + f", {len(db.regrasp.T_world_object)} handover poses (DP)")
        self.tag = gui.add_dropdown("colour clusters by", TAGS, initial_value=TAGS[0])
        self.tag.on_update(lambda _: self.recolour())
        self.labels = gui.add_checkbox("cluster labels", True)
        self.labels.on_update(lambda _: [setattr(label, "visible", self.labels.value) for label in self.cluster_labels])
        most = max(1, min(self.params.max_grasps, max(db.grasps[s].count for s in SIDES)))
        self.hands = {s: gui.add_checkbox(f"{s} grasps", s == "right") for s in SIDES}
        self.count = gui.add_slider("grasps per hand (best first)", 1, most, 1, min(12, most))
        for handle in (*self.hands.values(), self.count):
            handle.on_update(lambda _: self.draw_grasps())
        with gui.add_folder("Handover poses (DP)"):
            self.dp = gui.add_checkbox("show DP", True)
            self.dp.on_update(lambda _: self.show_pose(self.pose.value))
            self.pose = gui.add_slider("handover pose", 0, max(len(db.regrasp.T_world_object) - 1, 1), 1, 0)
            self.pose.on_update(lambda _: self.show_pose(self.pose.value))
            self.geometry = gui.add_dropdown("robot geometry", GEOMETRIES, initial_value=self.robot.shown)
            self.geometry.on_update(lambda _: self.robot.show(self.geometry.value))
            self.pose_md = gui.add_markdown("")

    def recolour(self) -> None:
        """Colour every cluster by the tag chosen: a hue when Contacting (grey when not), or its Convexity."""
        clusters = self.db.clusters
        if self.tag.value == "Contacting":
            colours = cluster_colours(clusters.contacting)
        else:
            colours = [CONVEXITY_RGB[int(v)] for v in clusters.convexity]
        for node, rgb in zip(self.cluster_nodes, colours):
            node.color = rgb255(rgb)

    def draw_grasps(self) -> None:
        """The best ``count`` grasps of each hand ticked, as gripper outlines on the part (object frame)."""
        n = int(self.count.value)
        for side in SIDES:
            grasps = self.db.grasps[side]
            outlines = gripper_outlines(grasps.T_object_tool[:n], grasps.width[:n], RenderParams().finger_length)
            if side in self.grasp_nodes:
                self.grasp_nodes[side].remove()
            self.grasp_nodes[side] = self.server.scene.add_line_segments(
                f"/part/grasps/{side}", segments_of(outlines), rgb255(GRASP_RGB[side]), thickness=2,
                thickness_units="screen", visible=bool(self.hands[side].value))

    def show_pose(self, m: int) -> None:
        """Handover pose ``m``: the part there, both arms at the first reachable pair of grasps free of each other."""
        dp, visible = self.db.regrasp, bool(self.dp.value)
        self.dp_axes.visible = visible
        for node in self.pair_nodes.values():
            node.visible = visible
        place(self.part, dp.T_world_object[m] if visible else np.eye(4))
        values = dict(self.spec.home)
        pair = self._free_pair(m)
        words = (f"pose {m}: right reaches {len(dp.reach['right'].at(m)[0])} grasps, left "
                 f"{len(dp.reach['left'].at(m)[0])}")
        if pair is None:
            words += "; no reachable pair of grasps leaves the hands free of each other"
        for side, (grasp, q_arm) in (pair or {}).items():
            values.update(zip(self.spec.arms[side].joints, map(float, q_arm)))
            T_world_tool = dp.T_world_object[m] @ self.db.grasps[side].T_object_tool[grasp]
            outline = gripper_outlines(T_world_tool[None], self.db.grasps[side].width[grasp:grasp + 1],
                                       RenderParams().finger_length)
            self.pair_nodes[side].points = segments_of(outline)
            words += f"; {side} grasp #{grasp}"
        self.pose_md.content = words if visible else "DP hidden: the part sits at the world origin"
        self.robot.pose(self._configuration(values))

    def _free_pair(self, m: int) -> dict | None:
        """The first (right grasp, left grasp) reachable at pose ``m`` whose hands are free of each other, with
        each arm's joint values: ``{side: (grasp, q_arm)}``; None when no pair is."""
        dp = self.db.regrasp
        (right, q_right), (left, q_left) = dp.reach["right"].at(m), dp.reach["left"].at(m)
        if not len(right) or not len(left):
            return None
        free = dp.pairs_free()[np.ix_(right, left)]
        hits = np.argwhere(free)
        if not len(hits):
            return None
        i, j = hits[0]
        return {"right": (int(right[i]), q_right[i]), "left": (int(left[j]), q_left[j])}

    def _configuration(self, values: dict[str, float]) -> np.ndarray:
        """The robot's configuration (nq,): the named joints' ``values`` (rad), the others at pinocchio's neutral."""
        model = self.robot.model.model
        q = pin.neutral(model)
        for name, value in values.items():
            if model.existJointName(name):
                q[model.idx_qs[model.getJointId(name)]] = value
        return q
