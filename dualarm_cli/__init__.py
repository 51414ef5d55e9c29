"""dualarm: dual-arm manipulation planning after K. Harada."""

__version__ = "0.1.0"
