"""The core layer: the frozen plan, the Taichi fields and kernels, the step as named stages, Simulation."""
