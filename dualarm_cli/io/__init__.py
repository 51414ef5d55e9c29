"""Input and output at the edges: meshes, robot descriptions, scenes. Nothing below reads files."""
