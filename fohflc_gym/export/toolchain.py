"""The system C compiler: find it, build an export into an object or a shared library, size it.

The flags are those the equality of torques is claimed for: ISO C99, ``-O2``, no fast-math (the
default; it would let the compiler reassociate sums) and ``-ffp-contract=off`` (no fused
multiply-add: the engine rounds every product and sum separately).
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

#: Flags every build uses (and the only ones the bit-for-bit claim is made for).
CFLAGS = ("-std=c99", "-O2", "-ffp-contract=off")
#: What the tests compile with as well: the module must be warning-free ISO C99.
STRICT_CFLAGS = ("-Wall", "-Wextra", "-pedantic", "-Werror")
#: Compilers tried in order when ``CC`` is not set.
COMPILERS = ("cc", "gcc", "clang")


class CompileError(ValueError):
    """The C compiler failed (its message is included) or none was found."""


def find_compiler() -> str | None:
    """The C compiler to use: ``$CC`` if set (and found), else the first of ``cc``, ``gcc``,
    ``clang`` on the PATH; None if there is none."""
    cc = os.environ.get("CC")
    if cc:
        found = shutil.which(cc.split()[0])
        if found:
            return found
    for name in COMPILERS:
        found = shutil.which(name)
        if found:
            return found
    return None


def _require(cc: str | None) -> str:
    cc = cc or find_compiler()
    if cc is None:
        raise CompileError("no C compiler found (looked for $CC, then cc, gcc, clang on the "
                           "PATH); install one (e.g. `apt-get install gcc`) or set CC")
    return cc


def compiler_version(cc: str | None = None) -> str:
    """The first line of ``cc --version`` (``"unknown"`` if it does not say)."""
    try:
        out = subprocess.run([_require(cc), "--version"], capture_output=True, text=True,
                             timeout=30).stdout
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return out.splitlines()[0].strip() if out.strip() else "unknown"


def _run(cmd: list[str]) -> None:
    try:
        res = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    except OSError as exc:
        raise CompileError(f"could not run the C compiler {cmd[0]}: {exc}") from None
    if res.returncode != 0:
        raise CompileError(f"`{' '.join(cmd)}` failed:\n{res.stderr.strip()}")


def _atomic_build(out: Path, build) -> Path:
    out = Path(out)
    fd, tmp = tempfile.mkstemp(prefix=f".{out.name}.", suffix=".tmp", dir=out.parent)
    os.close(fd)
    try:
        build(tmp)
        os.replace(tmp, out)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return out


def compile_object(source: str | Path, out: str | Path, cc: str | None = None,
                   extra: tuple[str, ...] = ()) -> Path:
    """``cc CFLAGS extra -c source -o out``; CompileError with the compiler's message."""
    cc = _require(cc)
    src = Path(source)
    return _atomic_build(Path(out), lambda tmp: _run(
        [cc, *CFLAGS, *extra, "-I", str(src.parent), "-c", str(src), "-o", tmp]))


def compile_shared(sources, out: str | Path, cc: str | None = None,
                   extra: tuple[str, ...] = ()) -> Path:
    """A shared library ``out`` from the C ``sources`` (``-shared -fPIC``, linked with libm);
    written atomically, so concurrent builds of the same library do not see a half file."""
    cc = _require(cc)
    srcs = [Path(s) for s in ([sources] if isinstance(sources, (str, Path)) else sources)]
    inc = sorted({str(s.parent) for s in srcs})
    return _atomic_build(Path(out), lambda tmp: _run(
        [cc, *CFLAGS, *extra, "-shared", "-fPIC", *[a for d in inc for a in ("-I", d)],
         *map(str, srcs), "-o", tmp, "-lm"]))


def object_sizes(obj: str | Path) -> dict[str, int] | None:
    """Bytes of code (``.text``), constants (``.rodata*``) and mutable data (``.data`` +
    ``.bss``) of an object file, from ``size -A``; None if ``size`` is not installed."""
    tool = shutil.which("size")
    if tool is None:
        return None
    res = subprocess.run([tool, "-A", str(obj)], capture_output=True, text=True, timeout=60)
    if res.returncode != 0:
        return None
    out = {"text": 0, "rodata": 0, "data": 0, "bss": 0}
    for line in res.stdout.splitlines():
        m = re.match(r"\s*(\.\S+)\s+(\d+)\s+\d+", line)
        if not m:
            continue
        sec, n = m.group(1), int(m.group(2))
        if sec == ".text" or sec.startswith(".text."):
            out["text"] += n
        elif sec.startswith(".rodata"):
            out["rodata"] += n
        elif sec == ".data" or sec.startswith(".data."):
            out["data"] += n
        elif sec == ".bss" or sec.startswith(".bss."):
            out["bss"] += n
    return out


__all__ = ["CFLAGS", "COMPILERS", "STRICT_CFLAGS", "CompileError", "compile_object",
           "compile_shared", "compiler_version", "find_compiler", "object_sizes"]
