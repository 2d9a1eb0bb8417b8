"""Taichi start-up for the tools: quiet, one `ti.init` per process, backend chosen by the caller."""
import contextlib
import io
import os

_ARCH = None


def quiet_taichi():
    os.environ.setdefault("ENABLE_TAICHI_HEADER_PRINT", "0")
    os.environ.setdefault("TI_LOG_LEVEL", "warn")


CACHE_BYTES = 1 << 30    # Taichi's offline kernel cache cap [bytes]


def init(arch="cpu", threads=None):
    """Initialise Taichi once (later calls with the same arch are no-ops). `threads` caps the CPU
    backend's worker threads (default: the environment's FPM_CPU_THREADS, else all cores)."""
    global _ARCH
    quiet_taichi()
    import taichi as ti
    if _ARCH is None:
        target = {"cpu": ti.cpu, "cuda": ti.cuda, "vulkan": ti.vulkan, "gpu": ti.gpu,
                  "metal": ti.metal, "opengl": ti.opengl}[arch]
        # ti.init prints "[Taichi] Starting on arch=…" on stdout unconditionally; keep stdout clean
        # for `fpm run` (the result JSON goes there)
        threads = threads or int(os.environ.get("FPM_CPU_THREADS", "0") or 0)
        extra = {"cpu_max_num_threads": threads} if threads else {}
        # the kernel cache: Taichi's default cap (100 MB, least recently used 25% dropped when
        # full) is smaller than what the test suite, the accuracy study and the lessons compile
        # (one set of kernels per distinct simulation), so they recompiled what they had evicted
        with contextlib.redirect_stdout(io.StringIO()):
            ti.init(arch=target, offline_cache=True, offline_cache_max_size_of_files=CACHE_BYTES, **extra)
        _ARCH = arch
    return ti


def forget():
    """The next `init` runs `ti.init` again (after `taichi.reset()`: the test suite starts a fresh
    Taichi program for each test module)."""
    global _ARCH
    _ARCH = None


def actual_arch():
    """The backend Taichi runs on ("x64", "cuda", "vulkan", …): ti.init falls back to the CPU,
    with only a log line, when the requested GPU backend is missing."""
    import taichi as ti
    return ti.lang.impl.current_cfg().arch.name
