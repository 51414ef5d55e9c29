"""The database layout: schema version, kinds and the fixed dataset names (CONTRACT.md).

``docs/database.md`` documents every dataset and attribute. Bump ``SCHEMA_VERSION``
whenever a dataset's meaning, shape or presence changes; readers refuse other versions.
"""

from __future__ import annotations

SCHEMA_VERSION = 1
KINDS = ("object", "environment")

MESH_VERTICES = "/mesh/vertices"
MESH_FACES = "/mesh/faces"

# Clusters fields stored under /clusters/<field>, in the order of the Clusters record.
CLUSTERS_GROUP = "/clusters"
