"""FPM Studio engine: the finite particle method of Lopes (2015) in Taichi kernels.

The engine never imports `render`. It never calls `ti.init`: the caller picks the backend
(`tools.backend.init`)."""
