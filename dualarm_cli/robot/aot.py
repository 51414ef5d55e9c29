"""The numba kernels compiled ahead of time: ``python -m dualarm_cli.robot.aot`` (``make install`` runs it).

Two kernels: the IK's (``_ik_kernel.solve_batch`` -> ``_ik_aot``) and the sphere screen's
(``_sphere_kernel.screen`` -> ``_sphere_aot``, :mod:`.screen`); what follows says it of the IK's.

numba's just-in-time kernel (:mod:`._ik_kernel`) costs every process about 0.5 s of CPU
before its first IK even when it is cached: 0.2 s to import numba, 0.3 s for numba to start
its compiler infrastructure and load the cached code. This compiles the same function
(``_ik_kernel.solve_batch``, the one source) with ``numba.pycc`` into the extension module
``dualarm_cli/robot/_ik_aot``, which imports in milliseconds without numba.

The module records the SHA-256 of ``_ik_kernel.py`` it was compiled from;
:func:`~dualarm_cli.robot.ik.load_kernel` uses it only while that source is unchanged and
falls back to the JIT kernel otherwise (or when the module is missing: an install without a
C compiler, a wheel). Both give the same bytes (no fast-math: LLVM contracts no
multiply-add; tested). Compiling takes about 10 s of CPU and a C compiler.
"""

from __future__ import annotations

import hashlib
import importlib
import os
import sys
import sysconfig
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
MODULE = "_ik_aot"
SOURCE = HERE / "_ik_kernel.py"

# solve_batch's one specialisation (what solve_ik passes: C arrays of float64, a bool mask, scalars)
SIGNATURE = ("Tuple((f8[:, ::1], b1[::1], f8[::1], f8[::1], i8[::1]))("
             "f8[:, :, ::1], f8[:, ::1], f8[:, ::1], f8[:, :, ::1], f8[:, :, ::1], f8[:, ::1], f8[::1], "
             "f8[::1], f8[::1], f8[::1], f8[::1], f8[:, :, ::1], f8[:, ::1], f8[:, ::1], b1[::1], "
             "u8, i8, i8, f8, f8, i8, f8, f8, f8, f8)")
# screen's (what SphereScreen.free passes: q, T_object, object_joint, ints, floats, values, pairs, clearance, clusters)
SCREEN_SIGNATURE = ("b1[::1](f8[:, ::1], f8[:, :, ::1], i8, i8[::1], f8[::1], u1[::1], i8[:, ::1], f8[:, ::1], "
                    "i8[:, ::1])")

# screen_motion's (what SphereScreen.free_motion passes: q, T_object, object_joint, object_parent, T_parent_object, ints,
# floats, values, pairs, clearance, clusters, reach, windows)
MOTION_SIGNATURE = ("b1[::1](f8[:, ::1], f8[:, :, ::1], i8, i8, f8[:, ::1], i8[::1], f8[::1], u1[::1], i8[:, ::1], "
                    "f8[:, ::1], i8[:, ::1], f8[::1], i8[::1])")
# module -> (kernel source, kernel module, function, signature)
KERNELS = {MODULE: (SOURCE, "_ik_kernel", "solve_batch", SIGNATURE),
           "_sphere_aot": (HERE / "_sphere_kernel.py", "_sphere_kernel", "screen", SCREEN_SIGNATURE),
           "_motion_aot": (HERE / "_motion_kernel.py", "_motion_kernel", "screen_motion", MOTION_SIGNATURE)}
# the sources each compiled module is built from besides its kernel's own (its hash covers them all)
SHARED = {"_sphere_aot": (HERE / "distance_field.py", HERE / "kinematics.py"),
          "_motion_aot": (HERE / "_sphere_kernel.py", HERE / "distance_field.py", HERE / "kinematics.py")}


def source_hash(module: str = MODULE) -> int:
    """The first 63 bits of the SHA-256 of the kernel sources of ``module``, as the compiled module records it."""
    h = hashlib.sha256(KERNELS[module][0].read_bytes())
    for path in SHARED.get(module, ()):
        h.update(path.read_bytes())
    return int.from_bytes(h.digest()[:8], "big") >> 1


def module_path(module: str = MODULE) -> Path:
    """Where the compiled module lives: beside this file, with this interpreter's extension suffix."""
    return HERE / f"{module}{sysconfig.get_config_var('EXT_SUFFIX')}"


def compiled(module: str):
    """The compiled ``module`` when it exists and was compiled from the present kernel source, else None."""
    if not module_path(module).is_file():
        return None
    try:
        loaded = importlib.import_module(f".{module}", __package__)
    except ImportError:
        return None
    return loaded if loaded.source_hash() == source_hash(module) else None


def is_current(module: str | None = None) -> bool:
    """Whether the compiled ``module`` (None: every kernel's) exists and was compiled from its present source."""
    return all(compiled(m) is not None for m in ([module] if module else KERNELS))


def compile_kernel(module: str = MODULE) -> Path:
    """Compile the kernel of ``module`` (and ``source_hash``) into :func:`module_path`, written whole or not at all."""
    from numba.pycc import CC

    source, kernel, function, signature = KERNELS[module]
    code = importlib.import_module(f".{kernel}", __package__)
    digest = source_hash(module)

    def recorded_hash():
        return digest

    with tempfile.TemporaryDirectory(dir=HERE) as tmp:
        cc = CC(module)
        cc.output_dir = tmp
        cc.verbose = False
        cc.export(function, signature)(getattr(code, function).py_func)
        cc.export("source_hash", "i8()")(recorded_hash)
        cc.compile()
        built = Path(tmp) / module_path(module).name
        os.replace(built, module_path(module))
    return module_path(module)


def main() -> int:
    status = 0
    for module, (source, *_) in KERNELS.items():
        if is_current(module):
            print(f"{module_path(module)}: current")
            continue
        try:
            path = compile_kernel(module)
        except Exception as exc:  # no compiler, no numba.pycc: the JIT kernel serves, only start-up is slower
            print(f"{source.name} was not compiled ahead of time ({type(exc).__name__}: {exc}); "
                  "numba's just-in-time kernel is used instead", file=sys.stderr)
            status = 1
            continue
        print(f"{path}: compiled from {source.name}")
    return status


if __name__ == "__main__":
    sys.exit(main())
