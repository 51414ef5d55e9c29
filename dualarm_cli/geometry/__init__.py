"""Pure geometry on numpy arrays: planar clusters, convexity, support polygons, equilibrium."""
