"""A database's layout and values checked when it is opened, and the hash over everything it holds.

:func:`read_checked` reads every dataset and attribute the layout of ``docs/database.md``
names and checks, before anything uses them: the dtype (a float, an integer, a bool or a bit
table, never a string), the shape (the sizes V, F, C, ... agree across datasets), the values
(finite numbers; indices within the table they point into; CSR pointers that start at 0,
never decrease and end at the table's length; rigid poses; a positive mass). A fault raises
:class:`~dualarm_cli.errors.InputError` naming the dataset. :func:`data_digest` is the
SHA-256 over every dataset and attribute of the file (but the digest itself), recorded by the
writer and compared by the reader, so that an edit that keeps a valid layout is caught too.
"""

from __future__ import annotations

import hashlib
import json
import re
from typing import Any, NamedTuple

import h5py
import numpy as np

from ..errors import InputError
from ..io.robotfile import SIDES
from . import schema

FLOAT, INT, BOOL, BITS = "f", "iu", "b", "u"   # the dtype kinds numpy reports
KIND_NAMES = {FLOAT: "floats", INT: "integers", BOOL: "bools", BITS: "uint8 bits"}
POSE_TOL = 1e-6                                  # a stored pose's rotation is orthonormal to this, its last row exact


class Spec(NamedTuple):
    """One stored array: its kinds of dtype, its shape (ints, size names such as ``"C"``, or ``"L+1"``),
    an integer range ``(low, high)`` (``high`` a size name: indices into that table; inclusive low, exclusive
    high), and what else it must be (``"pose"``, ``"csr:NAME"`` pointers over size NAME, ``"nonnegative"``)."""

    kinds: str
    shape: tuple
    index: tuple | None = None
    rule: str | None = None


def _layout(kind: str) -> dict[str, Spec]:
    """Every array of a database of ``kind``, in the order their sizes are first met."""
    layout = {schema.MESH_VERTICES: Spec(FLOAT, ("V", 3)),
              schema.MESH_FACES: Spec(INT, ("F", 3), (0, "V")),
              "/mesh@mass": Spec(FLOAT, (), rule="positive" if kind == "object" else "nonnegative"),
              "/mesh@com": Spec(FLOAT, (3,)),
              "/clusters/area": Spec(FLOAT, ("C",), rule="nonnegative"),
              "/clusters/face_cluster": Spec(INT, ("F",), (0, "C")),
              "/clusters/normal": Spec(FLOAT, ("C", 3)),
              "/clusters/offset": Spec(FLOAT, ("C",)),
              "/clusters/centroid": Spec(FLOAT, ("C", 3)),
              "/clusters/convexity": Spec(INT, ("C",), (-1, 2)),
              "/clusters/contacting": Spec(BOOL, ("C",)),
              "/clusters/boundary_points": Spec(FLOAT, ("P", 3)),
              "/clusters/boundary_loop_cluster": Spec(INT, ("L",), (0, "C")),
              "/clusters/boundary_loop_start": Spec(INT, ("L+1",), rule="csr:P")}
    if kind != "object":
        return layout
    for side in SIDES:
        g, n = f"{schema.GRASPS_GROUP}/{side}", f"N_{side}"
        layout.update({f"{g}/width": Spec(FLOAT, (n,), rule="nonnegative"),
                       f"{g}/T_object_tool": Spec(FLOAT, (n, 4, 4), rule="pose"),
                       f"{g}/quality": Spec(FLOAT, (n,)),
                       f"{g}/source": Spec(INT, (n,), (0, 2)),
                       f"{g}/clusters": Spec(INT, (n, 2), (-1, "C")),
                       f"{g}/contacts": Spec(FLOAT, (n, 2, 3)),
                       f"{g}/depth": Spec(FLOAT, (n,))})
    layout[schema.HANDOVER_POSES] = Spec(FLOAT, ("M", 4, 4), rule="pose")
    for side in SIDES:
        h = schema.HANDOVER_REACH.format(side=side)
        layout.update({f"{h}/grasp": Spec(INT, (f"K_{side}",), (0, f"N_{side}")),
                       f"{h}/indptr": Spec(INT, ("M+1",), rule=f"csr:K_{side}"),
                       f"{h}/q": Spec(FLOAT, (f"K_{side}", "A"))})
    layout.update({f"{schema.HANDS_FREE}@n_left": Spec(INT, (), (0, None)),
                   schema.HANDS_FREE: Spec(BITS, ("N_right", "N_left/8")),
                   schema.REST_POSES: Spec(FLOAT, ("R", 4, 4), rule="pose"),
                   schema.REST_MARGIN: Spec(FLOAT, ("R",)),
                   **{schema.REST_FREE.format(side=side): Spec(BITS, ("R", f"N_{side}/8")) for side in SIDES}})
    return layout


class Contents(NamedTuple):
    """Everything an HDF5 file holds, read in one pass: ``datasets`` by absolute name (``/mesh/vertices``),
    ``attrs`` by the absolute name of their group or dataset (the root's under ``/``), and the ``groups``."""

    datasets: dict[str, np.ndarray]
    attrs: dict[str, dict[str, Any]]
    groups: set[str]


def read_contents(f: h5py.File, where: str, root: dict[str, Any] | None = None) -> Contents:
    """Every dataset and attribute of ``f``, each read once (the layout check and the digest share them; ``root``:
    the root's attributes if already read); a dataset or attribute that cannot be read: an InputError beginning
    with ``where`` and naming it."""
    contents = Contents({}, {"/": read_attrs(f, "/", where) if root is None else root}, {"/"})

    def visit(name: str) -> None:
        path = "/" + name
        try:
            oid = h5py.h5o.open(f.id, name.encode())
        except (ValueError, KeyError, OSError) as exc:
            raise _fault(where, path, f"is unreadable ({exc})") from None
        contents.attrs[path] = read_attrs(f[name], path, where) if h5py.h5a.get_num_attrs(oid) else {}
        if isinstance(oid, h5py.h5d.DatasetID):
            try:
                contents.datasets[path] = _read_dataset(oid, lambda: f[name][()])
            except (ValueError, TypeError, OSError) as exc:
                raise _fault(where, path, f"is unreadable ({exc})") from None
        else:
            contents.groups.add(path)

    f.visit(visit)   # names only, not an h5py object per name (bench/README.md, "Opening a database")
    return contents


def _read_dataset(oid: h5py.h5d.DatasetID, fallback) -> np.ndarray:
    """A dataset's values: numbers read straight into an array of its dtype and shape (what h5py's ``obj[()]``
    gives for them), anything else (strings, compounds, an empty dataspace) by h5py's ``fallback``."""
    dtype, shape = oid.dtype, oid.shape
    if dtype.kind not in "biuf" or shape is None or dtype.subdtype is not None:
        return np.asarray(fallback())
    values = np.empty(shape, dtype)
    if values.size:
        oid.read(h5py.h5s.ALL, h5py.h5s.ALL, values)
    return values


def read_attrs(obj: h5py.HLObject, name: str, where: str) -> dict[str, Any]:
    """The attributes of the group or dataset ``obj`` (``name`` in messages), as h5py reads them."""
    try:
        return dict(obj.attrs.items()) if h5py.h5a.get_num_attrs(obj.id) else {}   # most have none: skip h5py
    except (ValueError, TypeError, OSError) as exc:
        raise _fault(where, name, f"has unreadable attributes ({exc})") from None


def read_checked(contents: Contents, kind: str, where: str) -> dict[str, np.ndarray]:
    """Every array of the layout of ``kind``, by name (an attribute as ``GROUP@NAME``), each checked; else an
    InputError beginning with ``where`` (the database as the user named it) and naming the dataset."""
    sizes: dict[str, int] = {}
    arrays = {}
    for name, spec in _layout(kind).items():
        value = _array(contents, name, where)
        if value.dtype.kind not in spec.kinds:
            raise _fault(where, name, f"holds {value.dtype} values, expected {KIND_NAMES[spec.kinds]}")
        _check_shape(value.shape, spec.shape, sizes, where, name)
        _check_values(value, spec, sizes, where, name)
        arrays[name] = value
    if kind == "object" and int(arrays[f"{schema.HANDS_FREE}@n_left"]) != sizes["N_left"]:
        raise _fault(where, f"{schema.HANDS_FREE}@n_left", f"is {int(arrays[f'{schema.HANDS_FREE}@n_left'])}, "
                                                            f"but /grasps/left holds {sizes['N_left']} grasps")
    return arrays


def _array(contents: Contents, name: str, where: str) -> np.ndarray:
    group, _, attribute = name.partition("@")
    if attribute and attribute in contents.attrs.get(group, {}):
        return np.asarray(contents.attrs[group][attribute])
    if not attribute and group in contents.datasets:
        return contents.datasets[group]
    if not attribute and group in contents.groups:
        raise _fault(where, name, "is a group, not a dataset")
    raise _fault(where, name, "is missing")


def _check_shape(shape: tuple, expected: tuple, sizes: dict[str, int], where: str, name: str) -> None:
    """``shape`` against ``expected``, binding the sizes first met (``"L+1"`` binds L; ``"N_left/8"``, the bytes
    of a bit row, needs N_left bound)."""
    def text(dims):
        return "(" + ", ".join(str(d) for d in dims) + ("," if len(dims) == 1 else "") + ")"

    ok = len(shape) == len(expected)
    for found, dim in zip(shape, expected) if ok else ():
        size = _size(dim, sizes)
        if size is None:
            size_name, _, plus = str(dim).partition("+")
            sizes[size_name] = max(found - int(plus or 0), 0)
            size = sizes[size_name] + int(plus or 0)
        ok = ok and found == size
    if not ok:
        known = tuple(d if isinstance(d, int) or _size(d, sizes) is None else f"{d}={_size(d, sizes)}" for d in expected)
        raise _fault(where, name, f"has shape {text(shape)}, expected {text(known)}"
                                  + (" (the sizes of the other datasets)" if known != expected else ""))


def _size(dim: int | str, sizes: dict[str, int]) -> int | None:
    """The size a dimension must have: an int, a bound size name, NAME+k, or NAME/8 (rounded up); None if unbound."""
    if isinstance(dim, int):
        return dim
    name, op, k = re.fullmatch(r"(\w+)([+/]?)(\d*)", dim).groups()
    if name not in sizes:
        return None
    return sizes[name] + int(k) if op == "+" else -(-sizes[name] // int(k)) if op == "/" else sizes[name]


def _check_values(value: np.ndarray, spec: Spec, sizes: dict[str, int], where: str, name: str) -> None:
    if value.dtype.kind == "f" and not np.isfinite(value).all():
        bad = np.argwhere(~np.isfinite(np.atleast_1d(value)))[0]
        raise _fault(where, name, f"holds {np.atleast_1d(value)[tuple(bad)]} at {tuple(int(i) for i in bad)}; "
                                  "every number must be finite")
    if spec.index is not None and value.size:
        low, high = spec.index
        high = sizes[high] if isinstance(high, str) else high
        if value.min() < low or (high is not None and value.max() >= high):
            raise _fault(where, name, f"holds {value.min() if value.min() < low else value.max()}, outside "
                                      f"{low}..{'' if high is None else high - 1}")
    rule = spec.rule or ""
    if rule == "positive" and not value > 0:
        raise _fault(where, name, f"is {float(value)}; it must be positive")
    if rule == "nonnegative" and value.size and value.min() < 0:
        raise _fault(where, name, f"holds {value.min()}; it must not be negative")
    if rule == "pose" and len(value):
        R = value[:, :3, :3]
        error = np.abs(np.einsum("nji,njk->nik", R, R) - np.eye(3)).max(axis=(1, 2))
        bad = np.flatnonzero((error > POSE_TOL) | np.any(value[:, 3] != [0, 0, 0, 1], axis=1)
                             | (np.linalg.det(R) < 0))
        if len(bad):
            raise _fault(where, name, f"[{bad[0]}] is not a rigid pose (a rotation and a translation, "
                                      "last row 0 0 0 1)")
    if rule.startswith("csr:"):
        end = sizes[rule[4:]]
        if value[0] != 0 or value[-1] != end or np.any(np.diff(value) < 0):
            raise _fault(where, name, f"is not a table of pointers from 0 to {end} that never decrease "
                                      f"(starts at {value[0]}, ends at {value[-1]}, smallest step {np.diff(value).min(initial=0)})")


def _fault(where: str, name: str, what: str) -> InputError:
    dataset = name.replace("@", " attribute ") if "@" in name else f"dataset {name}"
    return InputError(f"{where}: {dataset} {what}; the database is corrupt or was edited: rebuild it with "
                      "`dualarm build-db`")


def data_digest(contents: Contents) -> str:
    """SHA-256 over every dataset (name, dtype, shape, bytes) and every attribute of the file, in name order,
    but the root attribute that records it (:data:`schema.DIGEST_ATTR`). A dataset's bytes go to hashlib as
    they are in memory, not copied."""
    digest = hashlib.sha256()
    for name in sorted(contents.attrs):
        digest.update(f"\0{name[1:]}\0".encode())
        attrs = contents.attrs[name]
        for key in sorted(attrs):
            if not (name == "/" and key == schema.DIGEST_ATTR):
                digest.update(f"{key}={_canonical(attrs[key])}\0".encode())
        if name in contents.datasets:
            data = contents.datasets[name]
            digest.update(f"{data.dtype.str}{data.shape}".encode())
            digest.update(np.ascontiguousarray(data).data if data.dtype.kind in "biuf" else
                          _canonical(data).encode())
    return digest.hexdigest()


def _canonical(value: Any) -> str:
    """An attribute or non-numeric dataset as text that round-trips the same on every read."""
    value = value.tolist() if isinstance(value, (np.ndarray, np.generic)) else value
    return json.dumps(value, default=lambda v: v.decode(errors="replace") if isinstance(v, bytes) else repr(v))
