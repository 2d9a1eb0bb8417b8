/* The best plain C the team could write for the engine's gather step (fpm bench, end to end).

   The same step as the engine's gather layout (engine/core/stages.py) on the same lattice:
   pass 1 over the rods (Hooke, the elastic–perfectly-plastic return map, axial damping, the
   damping power summed), each storing its force vector; pass 2 over the particles, summing the
   constant nodal loads and their rods' stored forces over the CSR adjacency (as first node: the
   rods in order; as second node: through adj_end), supports, a = F/m and the integrator's update
   (verlet: closing half kick, then the next step's kick and drift; taylor2: x += v dt + a dt²/2,
   v += a dt; euler: v += a dt, x += v dt). f64 throughout.

   Its choices (what they give on this machine: docs/performance.md):
   - one OpenMP parallel region for a whole block of steps, the two loops as `omp for` with a
     static schedule (a barrier between them, no fork and join per loop: at 1e3 rods a fork and
     join costs about as much as the loop: +22% at 1,008 rods on 2 threads, medians of 9 runs
     taken in turn with the plain version this replaced);
   - the rod's per-step data in one 16-byte record {i, j, 1/L0} (32-bit indices), its plastic
     strain beside it, and the material (EA, C, εt, εc) as rows of a table indexed by a 32-bit
     row number (a lattice has one row, which stays in L1);
   - the damping power summed per thread across the block (no reduction per step);
   - positions and velocities as (x, y) pairs: the two reads of a rod's end are one cache line.
   On a shared 2-core host the same A/B read −12% at 999,941 rods (107 against 121 M
   rod-updates/s, 9 runs each, the runs' spread ±30%): not settled there.
   OpenMP when compiled with -fopenmp (OMP_NUM_THREADS threads).

   usage: c_step FILE STEPS INTEGRATOR DT      (INTEGRATOR: verlet | taylor2 | euler)
   or, compiled with -shared -fPIC, a library (fpm bench times it in turn with the engine, block by
   block, in one process): c_step_load(FILE) once, then c_step_run(STEPS, INTEGRATOR, DT) per
   block — each block as the engine's `Simulation.advance(STEPS)`: Verlet's opening kick and drift
   at its start, the closing half kick without the next opening at its end.
   FILE: int32 n, nr; then f64 x[2n], v[2n], inv_m[n], fext[2n]; int32 fixed[2n];
         int32 rod_i[nr], rod_j[nr]; f64 L0[nr], EA[nr], C[nr], eps_t[nr], eps_c[nr];
         int32 rod_begin[n+1], end_start[n+1], adj_end[nr]     (rods sorted by first node)
   prints: seconds per step, then the damping energy and x[0] (so the work is not optimised away) */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#ifdef _OPENMP
#include <omp.h>
#endif

typedef struct { int i, j; double inv_l0; } Rod;          /* 16 bytes: what pass 1 reads per rod */
typedef struct { double ea, c, et, ec; } Material;       /* one row per distinct material */

static void *take(FILE *fh, size_t bytes) {
    void *p = malloc(bytes ? bytes : 1);
    if (!p || fread(p, 1, bytes, fh) != bytes) { fprintf(stderr, "c_step: short file\n"); exit(2); }
    return p;
}

static double now(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

static long n, nr, nmat;
static double *x, *v, *inv_m, *fext, *ep, *fv, *a;
static int *fixed, *rb, *es, *ae, *mat;
static Rod *rod;
static Material *table;
double c_step_dissipated = 0.0;    /* the damping energy of every step so far [J] */

double c_step_run(long steps, int integ, double dt);

/* The accelerations (and the plastic strains) of the initial state, as the engine's `prime`:
   Verlet's first half kick uses them. */
static void prime(void) { c_step_run(1, 3, 0.0); }

/* Reads FILE (the format above); 0 on success. */
int c_step_load(const char *path) {
    FILE *fh = fopen(path, "rb");
    if (!fh) { perror(path); return 2; }
    int hdr[2];
    if (fread(hdr, sizeof(int), 2, fh) != 2) { fclose(fh); return 2; }
    n = hdr[0]; nr = hdr[1];
    x = take(fh, 16 * n); v = take(fh, 16 * n); inv_m = take(fh, 8 * n); fext = take(fh, 16 * n);
    fixed = take(fh, 8 * n);
    int *ri = take(fh, 4 * nr), *rj = take(fh, 4 * nr);
    double *L0 = take(fh, 8 * nr), *EA = take(fh, 8 * nr), *C = take(fh, 8 * nr);
    double *et = take(fh, 8 * nr), *ec = take(fh, 8 * nr);
    rb = take(fh, 4 * (n + 1)); es = take(fh, 4 * (n + 1)); ae = take(fh, 4 * nr);
    fclose(fh);
    rod = malloc(sizeof(Rod) * (nr ? nr : 1)); mat = malloc(4 * (nr ? nr : 1));
    table = malloc(sizeof(Material) * (nr ? nr : 1));
    ep = calloc(nr ? nr : 1, 8); fv = calloc(2 * (nr ? nr : 1), 8); a = calloc(2 * n, 8);
    nmat = 0;
    for (long r = 0; r < nr; r++) {
        rod[r] = (Rod){ri[r], rj[r], 1.0 / L0[r]};
        long m = nmat - 1;           /* a lattice's rods share their row: look at the last one first */
        if (m < 0 || table[m].ea != EA[r] || table[m].c != C[r] || table[m].et != et[r] || table[m].ec != ec[r])
            for (m = 0; m < nmat; m++)
                if (table[m].ea == EA[r] && table[m].c == C[r] && table[m].et == et[r] && table[m].ec == ec[r]) break;
        if (m == nmat) table[nmat++] = (Material){EA[r], C[r], et[r], ec[r]};
        mat[r] = (int)m;
    }
    free(ri); free(rj); free(L0); free(EA); free(C); free(et); free(ec);
    prime();
    return 0;
}

/* STEPS steps (INTEGRATOR 0 verlet, 1 taylor2, 2 euler; 3: the prime, forces only); returns
   seconds per step. */
double c_step_run(long steps, int integ, double dt) {
    double t0 = now(), dissipated = 0.0;
    const double hdt = 0.5 * dt, hdt2 = 0.5 * dt * dt;
    #pragma omp parallel reduction(+:dissipated)
    {
        if (integ == 0 && steps > 0) {            /* the block's opening kick + drift */
            #pragma omp for schedule(static)
            for (long i = 0; i < 2 * n; i++) { v[i] += hdt * a[i]; x[i] += dt * v[i]; }
        }
        for (long s = 0; s < steps; s++) {
            double power = 0.0;
            #pragma omp for schedule(static)
            for (long r = 0; r < nr; r++) {
                const Rod q = rod[r];
                const Material m = table[mat[r]];
                const double dx = x[2*q.j] - x[2*q.i], dy = x[2*q.j+1] - x[2*q.i+1];
                const double len = sqrt(dx * dx + dy * dy), inv = 1.0 / len;
                const double ex = dx * inv, ey = dy * inv;
                const double eps = len * q.inv_l0 - 1.0;
                double p = ep[r];
                const double el = eps - p;
                if (el > m.et) { p = eps - m.et; ep[r] = p; }
                else if (el < -m.ec) { p = eps + m.ec; ep[r] = p; }
                const double vrel = (v[2*q.j] - v[2*q.i]) * ex + (v[2*q.j+1] - v[2*q.i+1]) * ey;
                const double fd = m.c * vrel, f = m.ea * (eps - p) + fd;
                power += fd * vrel;
                fv[2*r] = f * ex;
                fv[2*r+1] = f * ey;
            }                                      /* the barrier: every rod's force is stored */
            dissipated += power * dt;
            const int last = s == steps - 1;
            #pragma omp for schedule(static)
            for (long i = 0; i < n; i++) {
                double f0 = fext[2*i], f1 = fext[2*i+1];
                for (int r = rb[i]; r < rb[i+1]; r++) { f0 += fv[2*r]; f1 += fv[2*r+1]; }
                for (int k = es[i]; k < es[i+1]; k++) { f0 -= fv[2*ae[k]]; f1 -= fv[2*ae[k]+1]; }
                const double f[2] = {f0, f1};
                for (int c = 0; c < 2; c++) {
                    double ac = 0.0, vc = v[2*i+c];
                    if (fixed[2*i+c]) vc = 0.0; else ac = f[c] * inv_m[i];
                    a[2*i+c] = ac;
                    if (integ == 3) continue;      /* the prime: a only */
                    if (integ == 0) {
                        vc += hdt * ac;
                        if (!last) { vc += hdt * ac; x[2*i+c] += dt * vc; }
                    } else if (integ == 1) {
                        x[2*i+c] += dt * vc + hdt2 * ac;
                        vc += dt * ac;
                    } else {
                        vc += dt * ac;
                        x[2*i+c] += dt * vc;
                    }
                    v[2*i+c] = vc;
                }
            }                                      /* the barrier: the step is done */
        }
    }
    c_step_dissipated += dissipated;
    return (now() - t0) / (steps > 0 ? steps : 1);
}

/* Component k of the positions (2 per particle, in the file's order): the tests compare the
   C step with the engine's. */
double c_step_x(long k) { return k >= 0 && k < 2 * n ? x[k] : NAN; }

int c_step_integrator(const char *name) {
    return !strcmp(name, "verlet") ? 0 : !strcmp(name, "taylor2") ? 1 : !strcmp(name, "euler") ? 2 : -1;
}

int main(int argc, char **argv) {
    if (argc != 5) { fprintf(stderr, "usage: c_step FILE STEPS verlet|taylor2|euler DT\n"); return 2; }
    int integ = c_step_integrator(argv[3]);
    if (integ < 0 || c_step_load(argv[1]) != 0) return 2;
    double per = c_step_run(atol(argv[2]), integ, atof(argv[4]));
    printf("%.9g %.9g %.9g\n", per, c_step_dissipated, x[0]);
    return 0;
}
