"""What the memory allows (fpm bench): the measured bandwidth of this machine and the bytes one
rod-update moves, for the engine and for the C step (tools/c_step.c).

The bandwidth is STREAM's copy and triad (tools/bandwidth.c) on the threads the step uses,
arrays of 256 MiB each, the best of 10 repetitions. The bytes are a count, not a measurement:
every array a loop of the step reads is read once per loop, every array it writes is written
once and read once before (the cache line is fetched before it is stored: write-allocate), the
way STREAM's own arrays would be if they were the step's. Reads of one particle's data by
several rods of the same loop count once (a lattice keeps them in the caches: its rods are
sorted by first node). Divided by the rods: bytes per rod-update. A rate × those bytes over
the triad bandwidth is the fraction of what the memory can do; triad / bytes is the memory's
limit on the rate. Where the whole step fits the caches (1e3 rods: ~0.1 MiB) the fraction can
pass 100%: the limit there is the core, not the memory.
"""
import os
import shutil
import subprocess

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def bandwidth(tmp, threads=2, n=1 << 25, reps=10):
    """{'copy_GBps', 'triad_GBps', 'threads', 'doubles'} of this machine, or None without a C
    compiler."""
    cc = shutil.which("gcc") or shutil.which("cc")
    if cc is None:
        return None
    exe = os.path.join(tmp, "bandwidth")
    src = os.path.join(ROOT, "tools", "bandwidth.c")
    for flags in (["-fopenmp"], []):
        if subprocess.run([cc, "-O3", "-march=native", *flags, "-o", exe, src],
                          capture_output=True).returncode == 0:
            break
    else:
        return None
    env = dict(os.environ, OMP_NUM_THREADS=str(threads), OMP_PROC_BIND="close")
    p = subprocess.run([exe, str(n), str(reps)], capture_output=True, text=True, env=env, timeout=300)
    if p.returncode:
        return None
    copy, triad, used, count = p.stdout.split()[:4]
    return {"copy_GBps": float(copy), "triad_GBps": float(triad), "threads": int(used), "doubles": int(count)}


# the C step (tools/c_step.c), per step: (bytes per rod, bytes per particle)
#   rods, pass 1: record {i, j, 1/L0} 16, row number 4, εp read 8 (written only while yielding),
#                 the force vector written 16 + its write-allocate read 16
#         pass 2: the force vector read as first and as second node 2 × 16, adj_end 4
#   particles, pass 1: x and v read 2 × 16
#              pass 2: f_ext 16, 1/m 8, the support flags 8, the two CSR starts 8, x and v read
#                      and written 4 × 16, a written 16 + its write-allocate read 16
C_ROD_BYTES = 16 + 4 + 8 + 16 + 16 + 2 * 16 + 4
C_PARTICLE_BYTES = 2 * 16 + 16 + 8 + 8 + 8 + 4 * 16 + 16 + 16


def c_bytes_per_rod(particles, rods):
    """Bytes one rod-update of the C step moves by the count above (2D, f64)."""
    return (C_ROD_BYTES * rods + C_PARTICLE_BYTES * particles) / max(rods, 1)


def fraction_and_limit(rate, bytes_per_rod, bw):
    """(rate × bytes / triad: the share of the memory's bandwidth, triad / bytes: the memory's
    limit on the rate [rod-updates/s]); NaNs without a bandwidth."""
    if not bw or not bytes_per_rod or rate != rate:
        return float("nan"), float("nan")
    triad = bw["triad_GBps"] * 1e9
    return rate * bytes_per_rod / triad, triad / bytes_per_rod


def engine_bytes_per_rod(layout, integrator, particles, rods, real_bytes=8, dim=2, loads=True, team=False):
    """Bytes one rod-update of the engine's step moves by the same count (a lattice: rods,
    plasticity, damping, constant nodal loads, no gravity), from the loops of
    engine/core/stages.py and the fields of engine/core/device.py:
    gather (two-pass, the parallel layout) —
      eval_rods_store+plasticity+eval_rod_damping: rods.i, rods.j 4 + 4, L0 and 1/L0 2 × real
        (the strain is (len − L0)/L0: both are read), mat 4, εp real (written only while
        yielding), rod_fvec written dim × real + its write-allocate read; x and v read per
        particle;
      gather_particles+apply_supports+closing: rod_fvec read twice, adj_end 4 per rod; per
        particle begin and end_start 2 × 4, fext, fixed (i32 × dim), 1/m, x and v read and
        written (a kept in registers but at a block's last step; verlet takes the next opening
        in the same loop);
    gather run by a team (`team`, engine/core/team.py) — the same, but Verlet's opening is a
      loop of its own every step (x, v, a read; x, v written) and the particle pass stores a
      (written + allocated);
    fused (serial, one thread: everything in the caches at the sizes it runs) —
      clear_forces: f and fd written + allocated; eval_rod_forces+…: the rod arrays as above
        and f, fd read and written per particle (the scatter); apply_supports+closing: f, fd,
        fixed, 1/m, x, v, a read, x, v, a written."""
    vec, R = dim * real_bytes, real_bytes
    rod_pass = 4 + 4 + 2 * R + 4 + R
    if layout == "gather":
        per_rod = rod_pass + 2 * vec + 2 * vec + 4
        per_particle = 2 * vec + 2 * 4 + (vec if loads else 0) + 4 * dim + R + 4 * vec
        if team and integrator == "verlet":
            per_particle += 3 * vec + 2 * vec + 2 * vec
    else:
        per_rod = rod_pass
        per_particle = (2 * 2 * vec) + 2 * vec + 2 * 2 * vec + (vec if loads else 0) \
            + 2 * vec + 4 * dim + R + 3 * vec + 3 * vec
    return (per_rod * rods + per_particle * particles) / max(rods, 1)
