"""The parts of a picture as one GLB file (binary glTF 2.0) for any 3D viewer, via trimesh.

trimesh writes the meshes and nodes; a picture's :class:`~.records.Animation` is then added
to the file's glTF JSON and binary chunk here (trimesh writes no animations): one
``animation`` whose samplers share one input accessor of keyframe times and give each
moving node its translation and rotation (LINEAR interpolation, glTF 2.0 section 3.11).
"""

from __future__ import annotations

import json
import struct
from pathlib import Path

import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

from ..io.files import atomic_output
from .camera import look_from
from .records import Animation, Picture

GLB_MAGIC, JSON_CHUNK, BIN_CHUNK = 0x46546C67, 0x4E4F534A, 0x004E4942
_FLOAT = 5126   # glTF componentType of float32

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
    if picture.animation is not None:
        group = f"panel 1: {picture.panels[0].title}"
        data = with_animation(data, picture.animation, {f"{group}/{name}": track
                                                        for name, track in picture.animation.tracks.items()})
    with atomic_output(path, "--glb") as tmp:
        tmp.write_bytes(data)
    return path


def _mesh(part) -> trimesh.Trimesh:
    material = trimesh.visual.material.PBRMaterial(baseColorFactor=[*part.rgb, 1.0], metallicFactor=0.0,
                                                   roughnessFactor=0.8, doubleSided=True)
    mesh = trimesh.Trimesh(part.vertices, part.faces, process=False)
    mesh.visual = trimesh.visual.TextureVisuals(material=material)
    return mesh


def with_animation(glb: bytes, animation: Animation, tracks: dict[str, np.ndarray]) -> bytes:
    """The GLB ``glb`` with one animation moving the nodes named in ``tracks`` (node name ->
    world poses (K, 4, 4) at ``animation.times``); those nodes get translation/rotation in place
    of a matrix (glTF: an animated node has no matrix), set to their first keyframe. The poses
    are made relative to each node's parent (still nodes)."""
    tree, binary = read_glb(glb)
    T_world_parent = _parent_poses(tree)
    times = animation.times.astype(np.float32)
    if len(times) < 1 or np.any(np.diff(times) <= 0):
        raise ValueError("animation times must rise strictly (as float32)")
    index = {node.get("name"): i for i, node in enumerate(tree["nodes"])}
    views, accessors = tree.setdefault("bufferViews", []), tree.setdefault("accessors", [])
    chunks = [binary]

    def accessor(values: np.ndarray, kind: str, bounds: bool = False) -> int:
        data = np.ascontiguousarray(values, dtype=np.float32)
        offset = sum(len(c) for c in chunks)
        chunks.append(data.tobytes())       # float32: every piece stays 4-byte aligned
        views.append({"buffer": 0, "byteOffset": offset, "byteLength": data.nbytes})
        entry = {"bufferView": len(views) - 1, "componentType": _FLOAT, "count": len(data), "type": kind}
        if bounds:
            entry["min"] = np.atleast_1d(data.min(axis=0)).tolist()
            entry["max"] = np.atleast_1d(data.max(axis=0)).tolist()
        accessors.append(entry)
        return len(accessors) - 1

    time_accessor = accessor(times, "SCALAR", bounds=True)
    samplers, channels = [], []
    for name, T_world_node in tracks.items():
        if name not in index:
            raise ValueError(f"the GLB has no node {name!r} to animate")
        node = tree["nodes"][index[name]]
        T_parent_node = np.linalg.inv(T_world_parent[index[name]]) @ T_world_node
        translation = T_parent_node[:, :3, 3]
        rotation = Rotation.from_matrix(T_parent_node[:, :3, :3]).as_quat()    # x, y, z, w
        flips = np.concatenate([[1.0], np.sign(np.einsum("ij,ij->i", rotation[1:], rotation[:-1]) + 1e-12)])
        rotation *= np.cumprod(flips)[:, None]     # each quaternion on the same side as the one before: shortest arcs
        node.pop("matrix", None)
        node["translation"], node["rotation"] = translation[0].tolist(), rotation[0].tolist()
        for path, values, kind in (("translation", translation, "VEC3"), ("rotation", rotation, "VEC4")):
            samplers.append({"input": time_accessor, "output": accessor(values, kind), "interpolation": "LINEAR"})
            channels.append({"sampler": len(samplers) - 1, "target": {"node": index[name], "path": path}})
    tree.setdefault("animations", []).append({"name": "motion", "samplers": samplers, "channels": channels})
    binary = b"".join(chunks)
    tree["buffers"] = [{"byteLength": len(binary)}]
    return pack_glb(tree, binary)


def _parent_poses(tree: dict) -> dict[int, np.ndarray]:
    """For every node, the world pose (4, 4) of its parent (identity for a root), from the
    nodes' matrices (trimesh writes matrices; a TRS node is composed likewise)."""
    parent = {child: i for i, node in enumerate(tree["nodes"]) for child in node.get("children", [])}

    def local(i: int) -> np.ndarray:
        node = tree["nodes"][i]
        if "matrix" in node:
            return np.array(node["matrix"], dtype=float).reshape(4, 4).T    # glTF matrices are column-major
        T = np.eye(4)
        T[:3, :3] = Rotation.from_quat(node.get("rotation", [0, 0, 0, 1])).as_matrix() * node.get("scale", [1, 1, 1])
        T[:3, 3] = node.get("translation", [0, 0, 0])
        return T

    def world(i: int) -> np.ndarray:
        return local(i) if i not in parent else world(parent[i]) @ local(i)

    return {i: world(parent[i]) if i in parent else np.eye(4) for i in range(len(tree["nodes"]))}


def read_glb(glb: bytes) -> tuple[dict, bytes]:
    """The glTF JSON and the binary chunk (b"" if none) of a GLB file's bytes."""
    magic, version, length = struct.unpack_from("<3I", glb, 0)
    if magic != GLB_MAGIC or version != 2 or length != len(glb):
        raise ValueError("not a glTF 2.0 binary file")
    tree, binary, offset = None, b"", 12
    while offset < length:
        size, kind = struct.unpack_from("<2I", glb, offset)
        data = glb[offset + 8:offset + 8 + size]
        if kind == JSON_CHUNK:
            tree = json.loads(data)
        elif kind == BIN_CHUNK:
            binary = data
        offset += 8 + size
    return tree, binary


def pack_glb(tree: dict, binary: bytes) -> bytes:
    """A GLB file of glTF JSON ``tree`` and ``binary`` (chunks padded to 4 bytes: JSON with spaces, BIN with zeros)."""
    text = json.dumps(tree, separators=(",", ":")).encode("utf-8")
    text += b" " * (-len(text) % 4)
    binary += b"\0" * (-len(binary) % 4)
    chunks = struct.pack("<2I", len(text), JSON_CHUNK) + text
    if binary:
        chunks += struct.pack("<2I", len(binary), BIN_CHUNK) + binary
    return struct.pack("<3I", GLB_MAGIC, 2, 12 + len(chunks)) + chunks
