"""Taichi start-up for the tools: quiet, one `ti.init` per process, backend chosen by the caller."""
import contextlib
import io
import os

_ARCH = None


def quiet_taichi():
    os.environ.setdefault("ENABLE_TAICHI_HEADER_PRINT", "0")
    os.environ.setdefault("TI_LOG_LEVEL", "warn")


def init(arch="cpu"):
    """Initialise Taichi once (later calls with the same arch are no-ops)."""
    global _ARCH
    quiet_taichi()
    import taichi as ti
    if _ARCH is None:
        target = {"cpu": ti.cpu, "cuda": ti.cuda, "vulkan": ti.vulkan, "gpu": ti.gpu,
                  "metal": ti.metal, "opengl": ti.opengl}[arch]
        # ti.init prints "[Taichi] Starting on arch=…" on stdout unconditionally; keep stdout clean
        # for `fpm run` (the result JSON goes there)
        with contextlib.redirect_stdout(io.StringIO()):
            ti.init(arch=target, offline_cache=True)
        _ARCH = arch
    return ti


def actual_arch():
    """The backend Taichi runs on ("x64", "cuda", "vulkan", …): ti.init falls back to the CPU,
    with only a log line, when the requested GPU backend is missing."""
    import taichi as ti
    return ti.lang.impl.current_cfg().arch.name
