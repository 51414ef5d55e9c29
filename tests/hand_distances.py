"""Distances between the two arms and the object along a plan's motion, measured apart from the planner.

The robot's collision shapes are `dualarm check`'s (the URDF's ``<collision>`` elements as python-fcl geometries,
:class:`~dualarm_cli.check.robot.CheckRobot`), placed by pinocchio's frame FK of the rows, densely sampled on the
straight lines between them; the object is its mesh (trimesh, python-fcl) where the FK of the holding hand's tool
puts it. Nothing of the motion layer (its checker, its margins' bookkeeping) is used. The shapes are grouped per arm
into the gripper (the last arm link and the fingers) and the rest of the arm; each group is a python-fcl broad-phase
manager, and one ``distance`` query gives the least distance between two groups.
"""

from __future__ import annotations

from pathlib import Path

import fcl
import numpy as np
import pinocchio as pin
import trimesh

from dualarm_cli.check.robot import CheckRobot, fcl_mesh, fcl_transform
from dualarm_cli.io.robotfile import SIDES, load_robot_spec
from dualarm_cli.poses import pose_from_json


class HandDistances:
    """The least distances between the groups ``"<side> gripper"``, ``"<side> arm"`` and ``"object"`` of a plan's
    robot and part at full configurations in the plan's joint order."""

    def __init__(self, plan: dict):
        spec = load_robot_spec(plan["robot"]["description"])
        self.robot = CheckRobot(spec, spec.package_dirs)
        self.column = [plan["motion"]["joint_names"].index(n) for n in self.robot.names]
        self.tool = {s: self.robot.model.getFrameId(spec.arms[s].tool_frame) for s in SIDES}
        part = trimesh.load(Path(plan["object"]["mesh"]), force="mesh")
        part.apply_scale(plan["object"]["scale"])
        self.part = fcl.CollisionObject(fcl_mesh(part.vertices, part.faces))
        shapes = self.robot.shapes
        self.groups = {}
        for s in SIDES:
            on_arm = {i for i in range(len(shapes)) if self.robot.side_of[i] == s}
            self.groups[f"{s} gripper"] = sorted(self.robot.gripper[s])
            self.groups[f"{s} arm"] = sorted(on_arm - self.robot.gripper[s])
        self.objects = [fcl.CollisionObject(g) for g in self.robot.geometries]

    def at(self, q_plan: np.ndarray, T_world_object: np.ndarray, pairs) -> dict[tuple[str, str], float]:
        """(group, group) -> least distance (m) at the configuration ``q_plan`` (nq,, the plan's joint order), the
        object at ``T_world_object`` (4, 4), for each of ``pairs``."""
        model, data = self.robot.model, self.robot.data
        pin.framesForwardKinematics(model, data, np.asarray(q_plan)[self.column])
        for obj, shape in zip(self.objects, self.robot.shapes):
            obj.setTransform(fcl_transform(data.oMf[shape.frame_id].homogeneous @ shape.T_link_shape))
        self.part.setTransform(fcl_transform(T_world_object))
        out = {}
        for a, b in pairs:
            out[(a, b)] = self._least(self._manager(a), self._manager(b))
        return out

    def tool_pose(self, q_plan: np.ndarray, side: str) -> np.ndarray:
        """T_world_tool (4, 4) of ``side`` at ``q_plan`` (nq,, the plan's joint order) by pinocchio's frame FK."""
        model, data = self.robot.model, self.robot.data
        pin.framesForwardKinematics(model, data, np.asarray(q_plan)[self.column])
        return data.oMf[self.tool[side]].homogeneous.copy()

    def object_pose(self, q_plan: np.ndarray, side: str, grip: dict) -> np.ndarray:
        """Where the ``side`` hand holding with ``grip`` (the plan's ``holding`` entry) has the object (4, 4)."""
        return self.tool_pose(q_plan, side) @ np.linalg.inv(pose_from_json(grip["T_object_tool"]))

    def _manager(self, group: str):
        manager = fcl.DynamicAABBTreeCollisionManager()
        manager.registerObjects([self.part] if group == "object" else [self.objects[i] for i in self.groups[group]])
        manager.setup()
        return manager

    @staticmethod
    def _least(a, b) -> float:
        data = fcl.DistanceData()
        a.distance(b, data, fcl.defaultDistanceCallback)
        return float(data.result.min_distance)
