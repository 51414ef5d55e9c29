"""Pictures and GLB files of databases, placements and plans (``dualarm show``).

``inputs`` reads the files a picture is made from, ``scene`` assembles pictures as plain
records (no drawing), ``robot_meshes`` poses a robot's meshes, ``camera`` and ``raster``
are a numpy z-buffer renderer, ``draw`` composes panels and legends with matplotlib's
Agg backend into a PNG, ``glb`` writes the same parts for any 3D viewer.
"""
