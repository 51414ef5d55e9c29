"""Pictures and GLB files of databases, placements and plans (``dualarm show``).

``show`` reads a form's inputs (databases, ``placements`` JSON Lines, plans) and writes
the outputs; ``scene`` assembles pictures as plain ``records`` (no drawing);
``robot_meshes`` poses a robot's meshes; ``camera`` and ``raster`` are a numpy z-buffer
renderer; ``draw`` composes panels and legends with matplotlib's Agg backend into a PNG;
``glb`` writes the same parts for any 3D viewer.
"""
