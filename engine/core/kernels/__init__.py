"""Taichi functions, one per effect (STYLE §3). Each takes the simulation (`sim`, a
`ti.template()`) whose fields it reads and accumulates into; none assigns a force buffer except
`init_forces` and the gather passes. Loops inside them are parallel when called at a kernel's top level and serial
when called inside the fused many-steps loop (`Simulation._advance_fused`)."""
