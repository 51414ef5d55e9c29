"""The IK kernel compiled ahead of time: ``python -m dualarm_cli.robot.aot`` (``make install`` runs it).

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


def source_hash() -> int:
    """The first 63 bits of the SHA-256 of ``_ik_kernel.py``, as the compiled module records it."""
    return int.from_bytes(hashlib.sha256(SOURCE.read_bytes()).digest()[:8], "big") >> 1


def module_path() -> Path:
    """Where the compiled module lives: beside this file, with this interpreter's extension suffix."""
    return HERE / f"{MODULE}{sysconfig.get_config_var('EXT_SUFFIX')}"


def is_current() -> bool:
    """Whether the compiled module exists and was compiled from the present ``_ik_kernel.py``."""
    if not module_path().is_file():
        return False
    try:
        from . import _ik_aot
    except ImportError:
        return False
    return _ik_aot.source_hash() == source_hash()


def compile_kernel() -> Path:
    """Compile ``solve_batch`` (and ``source_hash``) into :func:`module_path`, written whole or not at all."""
    from numba.pycc import CC

    from . import _ik_kernel

    digest = source_hash()

    def recorded_hash():
        return digest

    with tempfile.TemporaryDirectory(dir=HERE) as tmp:
        cc = CC(MODULE)
        cc.output_dir = tmp
        cc.verbose = False
        cc.export("solve_batch", SIGNATURE)(_ik_kernel.solve_batch.py_func)
        cc.export("source_hash", "i8()")(recorded_hash)
        cc.compile()
        built = Path(tmp) / module_path().name
        os.replace(built, module_path())
    return module_path()


def main() -> int:
    if is_current():
        print(f"{module_path()}: current")
        return 0
    try:
        path = compile_kernel()
    except Exception as exc:  # no compiler, no numba.pycc: the JIT kernel serves, only start-up is slower
        print(f"the IK kernel was not compiled ahead of time ({type(exc).__name__}: {exc}); "
              "numba's just-in-time kernel is used instead", file=sys.stderr)
        return 1
    print(f"{path}: compiled from {SOURCE.name}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
