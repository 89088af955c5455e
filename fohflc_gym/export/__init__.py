"""A sampled controller as a self-contained C99 module (the core of ``fohflc export``).

`generate` turns a packed controller (`fohflc_gym.control.kernels.Packed`, sampled
timing) into one header and one source: ``init``/``reset``/``step`` on a caller-owned state
struct, no heap, no global mutable state, nothing beyond the C standard library. The C code is a
straight port of the compiled kernel the controller runs on (``HYBRID``, ``PID``, ``MODEL`` or
``SMC`` of `fohflc_gym.control.kernels`), operation for operation and in the same order, so in
double precision it computes the engine's torques bit for bit
(``docs/results/export/README.md``).
Each kernel owns its C: `generate` dispatches on the packed controller's kernel
(`.codegen.C_GENERATORS`; a new law adds its generator with `.codegen.register_c_generator`)
and refuses, naming what is missing, a kernel that has none.
`.toolchain` finds the system C compiler and builds the module.

The policy side (``agents.exported.CPolicy``) and the command (``fohflc export``) sit on top.
"""

from fohflc_gym.export.codegen import (
    PRECISIONS,
    ExportSpec,
    c_identifier,
    generate,
    header_name,
    library_name,
    source_name,
)
from fohflc_gym.export.toolchain import (
    CFLAGS,
    STRICT_CFLAGS,
    CompileError,
    compile_object,
    compile_shared,
    compiler_version,
    find_compiler,
    object_sizes,
)

__all__ = ["CFLAGS", "PRECISIONS", "STRICT_CFLAGS", "CompileError", "ExportSpec",
           "c_identifier", "compile_object", "compile_shared", "compiler_version",
           "find_compiler", "generate", "header_name", "library_name", "object_sizes",
           "source_name"]
