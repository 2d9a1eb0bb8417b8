"""The layout plan: every compile-time choice of a simulation, made once by one function
(`choose_plan`) from the model, its effects, the backend and the options, then frozen.

The kernels read only the plan for their branching (`ti.static(P.has_rods)`, `P.dim`, …): a
choice not taken is never compiled. Nothing else in the engine decides a layout.

Layouts (how a step's loops are arranged; the same stage functions in each):
  fused   many steps inside ONE kernel launch, serially: lecture-size scenes are bound by launch
          cost (FACTS.md: ≈ 60× faster than a launch per stage per step)
  gather  one launch per step, parallel loops, deterministic: rod forces reach the particles over
          a fixed CSR adjacency, in one of two ways (`rods_by`):
            "store"      rods store their end force, then particles sum them (two passes)
            "both_ends"  each particle evaluates its rods from both ends (one pass; the steps that
                         track the equilibrium residual need the damping forces apart)
          … or, on the CPU where nothing runs between the two store passes, all the steps of
          an advance() in ONE launch on a team of worker threads meeting at barriers (`team`,
          engine/core/team.py; auto takes it from TEAM_MIN elements: at 1,008 rods 170 against
          the fused layout's 105 M rod-updates/s, on 2 threads here)
  atomic  one launch per step, rod forces scattered with float atomic adds (not reproducible bit
          for bit, so `auto` never takes it)
"""
from dataclasses import dataclass

import numpy as np
import taichi as ti

from engine.core.integrators import INTEGRATORS

FUSED_MAX = 200_000     # particles + rods up to which the fused (serial, many-steps) layout runs
                        # (fpm bench: at 3e4 rods serial-fused ≈ 117 M rod-updates/s, parallel ≈ 20–40 M)
GATHER_MIN_RODS = 50_000  # rods from which the deterministic gather beats atomics (FACTS.md)
# Parallel layouts: rods (or particles) per ledger block, and elements per partial sum of
# `measure`. Fixed (never from the thread count), so the sums are bit-reproducible. Small,
# because Taichi's CPU backend hands out a parallel loop in tasks of at least 512 iterations
# (codegen_cpu.cpp, `cpu_block_dim_adaptive`): with 2,048-rod blocks a 1e6-rod pass had 489
# iterations, ONE task, and ran on one thread (measured: 6.9 ms per pass on 1 thread and on 2;
# 64-rod blocks, 3.9 ms on 2).
TEAM_MIN = 1_000         # particles + rods from which a team (engine/core/team.py) runs the steps
TEAM_PER_WORKER = 600    # … and at least this many a worker (fpm bench: below ~1e3 the barriers
                         # cost more than a second thread gains)
TEAM_MAX = 8             # workers at most
LEDGER_BLOCK = 64
MEASURE_BLOCK = 256
MEASURE_BLOCK_FUSED = 4096   # the serial layout: one thread anyway
LAYOUTS = ("auto", "fused", "gather", "atomic")


@dataclass(frozen=True)
class Plan:
    dim: int                # vector dimension: 2 (planar) or 3 (spatial)
    precision: str          # "f64" or "f32" (ledgers are f64 whatever it is)
    effects: frozenset      # engine/model/effects.py
    integrator: object      # engine/core/integrators.py
    layout: str             # "fused", "gather" or "atomic"
    rods_by: str            # "scatter", "store" or "both_ends" (see above)
    track_residual: bool    # the equilibrium residual max|f| on free components, every step
    static: bool            # dynamic relaxation: kinetic damping and a global load factor
    has_box: bool
    has_ground: bool
    ledger_block: int       # rods (or particles) per block of the damping/plastic ledgers
    n_ledger: int           # blocks of the ledgers
    measure_block: int      # elements per partial sum of `measure`
    n_measure: int          # blocks of `measure`'s partial sums
    has_cables: bool = False   # tension-only rods present: the rod law's slack branch is compiled
    beams: bool = False     # frames: particle rotations and bending (engine/core/kernels/beams.py)
    team: int = 0           # gather: worker threads that run a whole advance() in one launch
                            # (engine/core/team.py); 0: a launch per step

    # -- what the effects switch on (compile time) ------------------------------------------
    @property
    def real(self):
        return ti.f64 if self.precision == "f64" else ti.f32

    has_gravity = property(lambda self: "gravity" in self.effects)
    has_loads = property(lambda self: "loads" in self.effects)
    has_rods = property(lambda self: "rods" in self.effects)
    has_plasticity = property(lambda self: "plasticity" in self.effects)
    has_damping = property(lambda self: "damping" in self.effects)
    has_collisions = property(lambda self: "collisions" in self.effects)
    has_walls = property(lambda self: self.has_box or self.has_ground)

    @property
    def has_forces(self):
        """Gravity, loads or rods: without any (a disc scene) there is no force stage, a stays 0."""
        return self.has_gravity or self.has_loads or self.has_rods

    @property
    def fused(self):
        return self.layout == "fused"

    @property
    def shared_materials(self):
        """(Compile time.) The parallel layouts keep each rod's constants EA, C, εt, εc in a table
        of distinct rows that rods index (`rods.mat`): 4 bytes a rod instead of 32 where memory
        bandwidth bounds the step (fpm bench, 1e6 rods). The serial layout indexes the table by
        the rod itself (no extra load: lecture scenes live in the cache)."""
        return self.layout != "fused"

    @property
    def clear_in_opening(self):
        """Scatter layouts whose integrator opens the step: the opening loop also starts the
        force buffers (f = m·g), saving a loop."""
        return self.integrator.forces_after_opening and self.rods_by == "scatter" and self.has_forces

    @property
    def merge_opening(self):
        """Two-pass gather: the particle pass may take the NEXT step's opening (Verlet's kick and
        drift) when nothing runs between the two (no contacts, walls, kinetic damping or
        equilibrium check): the same operations in the same order, bit-identical."""
        # … and only where that pass exists: with no force stage (free particles, no gravity) the
        # step is the opening alone, and merging it away left later steps empty (found by
        # tests/test_behaviour.py: 800 steps moved a free particle by one)
        # a team launch never merges (engine/core/team.py: the bits would depend on the chunking)
        return (self.rods_by == "store" and self.integrator.forces_after_opening and self.has_forces
                and not (self.has_collisions or self.has_walls or self.static or self.track_residual)
                and not self.team)

    @property
    def a_per_block(self):
        """Two-pass gather: the particle pass stores a only on a block's last step (an advance()
        call), keeping it in registers on the others, where no later loop of the step and no
        opening of the next one reads the field: 16 bytes a particle written and its line read
        for ownership, each step (fpm bench, 999,941 rods: ~11 bytes per rod-update). Taylor2 and
        euler close in that pass and read a nowhere else; Verlet only when it merges the next
        opening (otherwise that opening reads a from the field)."""
        return (self.rods_by == "store" and self.has_forces
                and (self.merge_opening or not self.integrator.forces_after_opening))

    def damping_apart(self, write):
        """(Compile time.) Whether the damping forces go to their own buffer fd: for a refresh
        (reported apart) and for the equilibrium residual (it measures f without them); a plain
        step adds them to f."""
        return self.has_damping and (not write or self.track_residual)


def _team_size(model, effects, static, track, beams, gpu, team):
    """Workers for the team launch (0: none). Only where nothing runs between the gather's two
    passes (rods by store: no contacts, walls, kinetic damping, equilibrium check or frames), on
    the CPU with at least 2 threads, from TEAM_MIN elements. `team`: None chooses; 0 never (a
    launch per step); k asks for k workers (tests: the bits do not depend on it)."""
    walls = "walls" in effects and getattr(model, "walls", None) is not None and any(
        model.walls.get(k) is not None for k in ("box", "ground"))
    forces_ = bool({"gravity", "loads", "rods"} & set(effects))
    if gpu or not forces_ or static or track or beams or "collisions" in effects or walls or team == 0:
        return 0
    if team is not None:
        return max(1, int(team))
    threads = int(ti.lang.impl.current_cfg().cpu_max_num_threads)
    size = model.n_particles + model.n_rods
    w = min(threads, TEAM_MAX, size // TEAM_PER_WORKER)
    return w if size >= TEAM_MIN and w >= 2 else 0


def choose_plan(model, effects, integrator="verlet", precision="f64", layout="auto",
                stop_equilibrium=False, static=False, capacity=None, arch=None, team=None) -> Plan:
    """The one place where a simulation's layout is decided."""
    if integrator not in INTEGRATORS:
        raise ValueError(f"unknown integrator '{integrator}'")
    if layout not in LAYOUTS:
        raise ValueError(f"unknown layout '{layout}' (one of {', '.join(LAYOUTS)})")
    arch = arch if arch is not None else ti.lang.impl.current_cfg().arch
    # on a GPU a serial loop runs on one thread: auto takes the parallel layouts there
    gpu = arch not in (ti.x64, ti.arm64)
    if gpu and layout == "fused":
        raise ValueError("layout 'fused' runs serial loops, which Taichi's Vulkan backend does not run "
                         "correctly (measured); use 'auto', 'gather' or 'atomic' on a GPU backend")
    size = model.n_particles + model.n_rods
    # disc scenes stay serial at any size: their Gauss–Seidel sweeps are serial anyway
    # (fpm bench, 3e5 discs: fused 15.0, parallel 10.8 M particle-steps/s)
    discs = "collisions" in effects and model.n_rods < GATHER_MIN_RODS
    track = bool(stop_equilibrium) or bool(static)
    beams = getattr(model, "beams", None) is not None and "rods" in effects
    workers = _team_size(model, effects, static, track, beams, gpu, team) if layout in ("auto", "gather") else 0
    if layout == "auto":
        # never `atomic`: its float atomic adds sum in whatever order the threads come, so its
        # results are not reproducible bit for bit (docs/numerics.md); gather is, at any size;
        # a team runs the gather's steps on the CPU's threads in one launch (engine/core/team.py)
        layout = "fused" if not gpu and not workers and (size <= FUSED_MAX or discs) else "gather"
    rods_by = "scatter" if layout != "gather" else ("both_ends" if track else "store")
    walls = model.walls if "walls" in effects else None
    cap = capacity or {}
    biggest = max(1, cap.get("particles", model.n_particles), cap.get("rods", model.n_rods))
    if beams and layout != "fused":
        # the beam stages sum moments into the particles serially; the parallel layouts would
        # need their own adjacency for the end moments (not built): frames run fused
        raise ValueError(f"frames (type: beam) run in the fused layout on the CPU only, not '{layout}'"
                         + (" (the model is beyond the fused layout's size)" if size > FUSED_MAX else ""))
    block = biggest + 1 if layout == "fused" else LEDGER_BLOCK    # one block in the serial layout
    mblock = MEASURE_BLOCK_FUSED if layout == "fused" else MEASURE_BLOCK
    return Plan(dim=int(getattr(model, "dim", 2)), precision=precision, effects=frozenset(effects),
                integrator=INTEGRATORS[integrator], layout=layout, rods_by=rods_by,
                track_residual=track, static=bool(static),
                has_box=walls is not None and walls.get("box") is not None,
                has_ground=walls is not None and walls.get("ground") is not None,
                ledger_block=block, n_ledger=-(-biggest // block),
                measure_block=mblock, n_measure=-(-biggest // mblock),
                has_cables="rods" in effects and _has_cables(model), beams=beams,
                team=workers if layout == "gather" else 0)


def _has_cables(model) -> bool:
    """Whether the model has tension-only rods (Model.tension_only; absent: none)."""
    t = getattr(model, "tension_only", None)
    return t is not None and bool(np.any(t))
