"""The database layout: schema version, kinds and the fixed dataset names (docs/contract.md).

``docs/database.md`` documents every dataset and attribute. Bump ``SCHEMA_VERSION``
whenever a dataset's meaning, shape or presence changes; readers refuse other versions.
"""

from __future__ import annotations

SCHEMA_VERSION = 5   # 4: the pads' friction recorded as grasp.pad_friction (read by two-handed holds);
                     # 5: data_sha256 over every dataset and attribute (4 hashed only /mesh)
KINDS = ("object", "environment")
DIGEST_ATTR = "data_sha256"   # root attribute: db/validate.py's data_digest of everything else in the file

MESH_VERTICES = "/mesh/vertices"
MESH_FACES = "/mesh/faces"

# Clusters fields stored under /clusters/<field>, in the order of the Clusters record.
CLUSTERS_GROUP = "/clusters"

# Object databases only (schema 3: grasps carry their depth). GraspSet fields under /grasps/<side>/<field>.
GRASPS_GROUP = "/grasps"
# The regrasp set DP.
HANDOVER_POSES = "/regrasp/handover/T_world_object"
HANDOVER_REACH = "/regrasp/handover/{side}"            # indptr, grasp, q (CSR over handover poses)
HANDS_FREE = "/regrasp/hands_free"                     # bits; attribute n_left
REST_POSES = "/regrasp/rest/T_plane_object"
REST_MARGIN = "/regrasp/rest/margin"
REST_FREE = "/regrasp/rest/{side}_free"                # bits
