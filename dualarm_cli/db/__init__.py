"""Versioned HDF5 databases: the layout (schema.py) and reading/writing (hdf5.py)."""
