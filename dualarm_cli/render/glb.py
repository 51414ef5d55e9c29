"""The parts of a picture as one GLB file (binary glTF) for any 3D viewer, via trimesh."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

from ..io.files import atomic_output
from .camera import look_from
from .records import Picture

_GAP = 0.25  # share of a panel's width left between panels laid side by side


def glb_scene(picture: Picture) -> trimesh.Scene:
    """A scene with one node per panel (panels showing the same parts are written once).

    Each panel's node is shifted sideways (along its view's right axis) so that panels
    stand side by side as in the PNG; inside a panel's node every part is at its world
    pose. Parts sharing a ``mesh_key`` share one geometry.
    """
    scene = trimesh.Scene()
    written, offset = [], 0.0
    for i, panel in enumerate(picture.panels):
        if any(panel.parts is parts for parts in written):
            continue
        written.append(panel.parts)
        right = look_from(panel.view_direction)[:, 0]
        extent = panel.focus @ right
        span = float(extent.max() - extent.min())
        group = f"panel {i + 1}: {panel.title}"
        T_scene_panel = np.eye(4)
        T_scene_panel[:3, 3] = offset * right
        scene.graph.update(frame_from=scene.graph.base_frame, frame_to=group, matrix=T_scene_panel)
        offset += span * (1.0 + _GAP)
        for part in panel.parts:
            node = f"{group}/{part.name}"
            if part.mesh_key not in scene.geometry:
                scene.add_geometry(_mesh(part), geom_name=part.mesh_key, node_name=node,
                                   parent_node_name=group, transform=part.T_world_part)
            else:
                scene.graph.update(frame_from=group, frame_to=node, matrix=part.T_world_part,
                                   geometry=part.mesh_key)
    return scene


def write_glb(picture: Picture, path: Path) -> Path:
    """Write :func:`glb_scene` of ``picture`` to ``path`` atomically."""
    data = glb_scene(picture).export(file_type="glb")
    with atomic_output(path, "--glb") as tmp:
        tmp.write_bytes(data)
    return path


def _mesh(part) -> trimesh.Trimesh:
    material = trimesh.visual.material.PBRMaterial(baseColorFactor=[*part.rgb, 1.0], metallicFactor=0.0,
                                                   roughnessFactor=0.8, doubleSided=True)
    mesh = trimesh.Trimesh(part.vertices, part.faces, process=False)
    mesh.visual = trimesh.visual.TextureVisuals(material=material)
    return mesh
