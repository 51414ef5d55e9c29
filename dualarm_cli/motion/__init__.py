"""Motions between key postures: joint-space paths on OMPL, straight Cartesian segments, TOPP-RA timing.

See docs/motion.md. :class:`~.planner.MotionPlanner` is the one entry point of the
manipulation graph and of ``dualarm plan-motion``.
"""
