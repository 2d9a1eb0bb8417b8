"""Model and State on the device: Taichi fields, grouped by what they describe.

    ctl   counts and run control       n_particles, n_rods, gravity, stop_flag, load_level, …
    pt    particles (the model)        mass, inv_mass, fixed, x0, radius, weight
    rods  rods and their adjacency     i, j, L0, inv_L0, [mat], eps_t, eps_c, EA, C, begin, end_start, adj_end
    loads nodal and moving loads       node, force, ramp, schedules, paths
    st    the integrated state         x, v, a, eps_p, x_prev
    out   derived from the state       f, fd, reaction, rod_force, rod_fvec, fext
    led   ledgers (f64)                work_loads, diss_damping, diss_plastic, diss_contacts, energy
    cs    contacts and walls           the broad-phase grid, pairs, restitution, walls

Only the fields of the effects the plan calls for are allocated. Vectors have `P.dim`
components. Units are SI; N = particle capacity, R = rod capacity. Each group is plain data:
the kernels (engine/core/kernels/) take the groups they read and write as arguments.
"""
import numpy as np
import taichi as ti


class Group:
    """A named set of fields (attributes)."""

    def __init__(self, name):
        self.name = name

    def fields(self):
        return {k: v for k, v in vars(self).items() if isinstance(v, (ti.Field, ti.MatrixField))}


class Device:
    """Every field of one simulation, placed in two SNode trees of its own (see `_place`)."""

    CONTACT_SWEEPS = 4
    CONTACT_MARGIN = 0.25   # near pairs within 1.25·(r_i + r_j) are candidates

    def __init__(self, P, caps):
        self.caps = caps
        real, D = P.real, P.dim
        N, R, L, S_, M, PP = (caps[k] for k in ("particles", "rods", "loads", "schedule", "moving", "path"))
        pending = []

        def S(dtype, n, k=0):
            f = ti.Vector.field(k, dtype) if k else ti.field(dtype)
            pending.append((n, f, dtype in (ti.f64, ti.i64)))
            return f

        V = lambda n, dtype=real: S(dtype, n, D)
        self.ctl = c = Group("ctl")
        c.n_particles, c.n_rods, c.n_loads = S(ti.i32, ()), S(ti.i32, ()), S(ti.i32, ())
        c.n_moving, c.n_path = S(ti.i32, ()), S(ti.i32, ())
        c.gravity = V(())                 # [m/s²]
        c.residual = S(ti.f64, ())        # max |f| on free components at the last force evaluation [N]
        c.eq_count = S(ti.i32, ())        # consecutive steps below the equilibrium threshold
        c.eq_threshold = S(ti.f64, ())
        c.settle_time = S(ti.f64, ())
        c.stop_flag = S(ti.i32, ())
        c.steps_done = S(ti.i32, ())
        team_counters = []
        if P.team:                        # the team launch's counters (engine/core/team.py): element 0
            team_counters = [ti.field(ti.i32) for _ in range(6)]
            c.team_join, c.team_bar, c.team_state, c.team_gate, c.team_slow, c.team_score = team_counters
        if P.static:
            c.load_level = S(ti.f64, ())  # factor on every external force (load increments)
            c.ke, c.ke_prev = S(ti.f64, ()), S(ti.f64, ())
            c.ke_resets = S(ti.i32, ())

        self.pt = p = Group("pt")
        p.mass = S(real, N)               # lumped mass [kg]
        p.inv_mass = S(real, N)           # 1/m [1/kg] (0 for massless, fully supported nodes)
        p.fixed = V(N, ti.i32)            # restrained components
        p.x0 = V(N)                       # initial position [m]
        if P.has_collisions or P.has_walls:
            p.radius = S(real, N)
        if P.static and P.has_gravity:
            p.weight = V(N)               # m·g from the physical mass [N] (the relaxation's mass is fictitious)

        self.rods = r = Group("rods")
        r.i, r.j = S(ti.i32, R), S(ti.i32, R)
        r.L0 = S(real, R)                 # rest length [m]
        r.inv_L0 = S(real, R)             # 1/L0 [1/m] (no division in the step)
        # the material table: rows (εt, εc, EA, C), row m of rod r = forces.material_of(P, rods, r)
        # (the rod itself on the serial layout; `mat[r]` on the parallel ones, P.shared_materials)
        RM = caps.get("materials", R)
        if P.shared_materials:
            r.mat = S(ti.i32, R)
        r.eps_t = S(real, RM)             # elastic strain range in tension Fy_t/EA [-]
        r.eps_c = S(real, RM)             # elastic strain range in compression Fy_c/EA [-]
        r.EA = S(real, RM)                # axial stiffness [N]
        r.C = S(real, RM)                 # damping coefficient [N s/m]
        if P.has_cables:
            r.tension_only = S(ti.i32, RM)   # 1: a cable, no force while slack (docs/dynamics.md)
        # adjacency (rods sorted by first node): particle i begins rods begin[i] .. begin[i + 1] − 1
        # and ends rods adj_end[end_start[i] .. end_start[i + 1] − 1]
        r.begin, r.end_start = S(ti.i32, N + 1), S(ti.i32, N + 1)
        r.adj_end = S(ti.i32, R)

        self.loads = ld = Group("loads")
        ld.node, ld.force = S(ti.i32, L), V(L)
        ld.ramp = S(ti.f64, L)            # [s], 0: not ramped
        ld.sched_start, ld.sched_len = S(ti.i32, L), S(ti.i32, L)
        ld.sched_t, ld.sched_f = S(ti.f64, S_), S(ti.f64, S_)
        # moving loads (docs/scene-format.md): each along its rows of path_node/path_s
        ld.move_force = V(M)              # [N]
        ld.move_speed, ld.move_start = S(ti.f64, M), S(ti.f64, M)   # [m/s], [s]
        ld.move_ramp = S(ti.f64, M)       # [s], 0: not ramped
        ld.move_sched_start, ld.move_sched_len = S(ti.i32, M), S(ti.i32, M)
        ld.move_path_start, ld.move_path_len = S(ti.i32, M), S(ti.i32, M)
        ld.path_node = S(ti.i32, PP)      # particle index
        ld.path_s = S(ti.f64, PP)         # distance along the path from its first particle [m]
        if P.precision == "f32":          # where each load's point was at the last force evaluation
            ld.x_eval, ld.path_x_eval = V(L), V(PP)    # (f32: the work by displacement, forces.work_of)

        self.st = s = Group("st")
        s.x, s.v, s.a = V(N), V(N), V(N)  # [m], [m/s], [m/s²]
        s.eps_p = S(real, R)              # plastic strain [-]
        if P.has_collisions:
            s.x_prev = V(N)               # x at the start of the step (contact normals)

        self.out = o = Group("out")
        o.f, o.fd = V(N), V(N)            # external + elastic–plastic / damping forces [N]
        o.reaction = V(N)                 # support reactions [N]
        o.rod_force = S(real, R)          # elastic–plastic axial force EA(ε − εp) [N]
        if P.rods_by == "store":
            o.rod_fvec = V(R)             # a rod's force on its first node [N] (gather pass 1)
            if P.has_loads:
                o.fext = V(N)             # nodal loads per particle [N]

        self.led = e = Group("led")
        e.work_loads = S(ti.f64, ())      # external work of the nodal loads [J]
        e.diss_damping = S(ti.f64, P.n_ledger)  # energy dissipated by rod damping, per block [J]
        e.diss_plastic = S(ti.f64, P.n_ledger)  # energy dissipated by plastic flow, per block [J]
        if P.has_collisions or P.has_walls:   # energy removed by contacts and walls, per block [J]
            e.diss_contacts = S(ti.f64, P.n_ledger)
        e.energy = S(ti.f64, 10)          # `measure`'s totals (slots: Simulation._measure)
        e.energy_blk = S(ti.f64, P.n_measure * 4)   # its partial sums per block

        self.cs = k = Group("cs")
        k.revisit_all = False             # True: every pair in every sweep (tests: the skip is exact)
        k.margin = self.CONTACT_MARGIN
        if P.has_collisions:
            k.w = S(real, N)              # inverse mass for contacts (0: immovable)
            k.idx = S(ti.i32, N)          # the colliding particles
            k.n = S(ti.i32, ())
            k.live = S(ti.i32, ())        # of them in this step's grid: n, or 0 when a position is not finite
            # the grid's coarsening loop (contacts.build_grid) ends once the cells fit: with at
            # least 3^dim + 1 of them it always does (a grid of one cell and its padding)
            k.cell_capacity = 4 * N + 16 if D == 2 else 8 * N + 64
            k.pair_capacity = 8 * N + 16
            # as a field: a serial loop with a compile-time bound runs only its first few
            # iterations on Taichi's Vulkan backend (measured on lavapipe; run-time bounds work)
            k.max_sweeps = S(ti.i32, ())
            k.cell_count = S(ti.i32, k.cell_capacity)
            k.cell_start = S(ti.i32, k.cell_capacity + 1)
            k.cell_of = S(ti.i32, N)      # cell of colliding particle k
            k.slot_id, k.slot_cell = S(ti.i32, N), S(ti.i32, N)   # slots in cell order:
            k.slot_r, k.slot_x = S(real, N), V(N)                  # particle, cell, radius, position
            k.touched = S(ti.i32, N)      # the sweep that last moved a particle
            if not P.fused:
                k.pair_start = S(ti.i32, N)   # parallel layouts: each slot's first pair
            k.sweeps_done = S(ti.i32, ())  # Gauss–Seidel sweeps run (all steps): the stamp clock
            k.pair_i, k.pair_j = S(ti.i32, k.pair_capacity), S(ti.i32, k.pair_capacity)
            k.n_pairs, k.pair_overflow = S(ti.i32, ()), S(ti.i32, ())
            k.bb = S(real, 2 * D)         # bounding box lo, hi of the colliding particles
            k.origin = V(())
            k.h, k.h_min = S(real, ()), S(real, ())
            k.nc = S(ti.i32, D)           # cells per axis
            k.restitution = S(real, ())
        if P.has_walls:
            k.wall_e, k.wall_ground = S(real, ()), S(real, ())
            k.wall_box = S(real, 2 * D)   # lo then hi corner
        self._place(pending)
        if team_counters:
            # a tree of their own, each counter on a 64-byte line of its own: a worker spinning
            # on a counter beside the counts the loops read (n_rods, …) slowed the other
            # worker's loops ~3× (the line moved between the cores at every spin)
            fb = ti.FieldsBuilder()
            for f in team_counters:
                fb.dense(ti.i, 16).place(f)
            self._snode_trees.append(fb.finalize())

    def _place(self, pending):
        """Place the fields in two SNode trees of their own, one for the 8-byte types and one for
        the 4-byte ones: Taichi's Vulkan backend packs a tree's fields without alignment padding,
        and an f64 field at an offset of 4 mod 8 silently aliases the last element of the field
        before it (taichi-dev/taichi #8803; seen here as wrong forces on `--arch vulkan`)."""
        self._snode_trees = []
        for wide in (True, False):
            fb = ti.FieldsBuilder()
            for n, f, is_wide in pending:
                if is_wide == wide:
                    (fb.place(f) if n == () else fb.dense(ti.i, n).place(f))
            if any(w == wide for _, _, w in pending):
                self._snode_trees.append(fb.finalize())

    def groups(self):
        return [self.ctl, self.pt, self.rods, self.loads, self.st, self.out, self.led, self.cs]

    def memory_bytes(self) -> int:
        total = 0
        for g in self.groups():
            for v in g.fields().values():
                n = int(np.prod(v.shape)) if v.shape else 1
                comps = v.n * v.m if isinstance(v, ti.MatrixField) else 1
                total += n * comps * (8 if v.dtype in (ti.f64, ti.i64) else 4)
        return total
