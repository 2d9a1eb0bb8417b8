/* Plain C reference of the engine's gather step (fpm bench, end-to-end table).

   The same step as engine/core/simulation.py's gather layout on the same lattice: pass 1 over the
   rods (Hooke, elastic–perfectly-plastic return map, axial damping, the damping power summed),
   each storing its force on its first node; pass 2 over the particles, summing the constant
   nodal loads and their rods' stored forces over the CSR adjacency, supports, a = F/m and the
   integrator's update (verlet: closing half kick, then the next step's kick and drift;
   taylor2: x += v dt + a dt²/2, v += a dt; euler: v += a dt, x += v dt). f64 throughout.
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

static long n, nr;
static double *x, *v, *inv_m, *fext, *L0, *EA, *C, *et, *ec, *invL0, *ep, *fv, *a;
static int *fixed, *ri, *rj, *rb, *es, *ae;
double c_step_dissipated = 0.0;    /* the damping energy of every step so far [J] */

/* Reads FILE (the format above); 0 on success. */
int c_step_load(const char *path) {
    FILE *fh = fopen(path, "rb");
    if (!fh) { perror(path); return 2; }
    int hdr[2];
    if (fread(hdr, sizeof(int), 2, fh) != 2) { fclose(fh); return 2; }
    n = hdr[0]; nr = hdr[1];
    x = take(fh, 16 * n); v = take(fh, 16 * n); inv_m = take(fh, 8 * n); fext = take(fh, 16 * n);
    fixed = take(fh, 8 * n); ri = take(fh, 4 * nr); rj = take(fh, 4 * nr);
    L0 = take(fh, 8 * nr); EA = take(fh, 8 * nr); C = take(fh, 8 * nr);
    et = take(fh, 8 * nr); ec = take(fh, 8 * nr);
    rb = take(fh, 4 * (n + 1)); es = take(fh, 4 * (n + 1)); ae = take(fh, 4 * nr);
    fclose(fh);
    invL0 = malloc(8 * nr); ep = calloc(nr, 8); fv = calloc(2 * nr, 8); a = calloc(2 * n, 8);
    for (long r = 0; r < nr; r++) invL0[r] = 1.0 / L0[r];
    return 0;
}

/* STEPS steps (INTEGRATOR 0 verlet, 1 taylor2, 2 euler); returns seconds per step. */
double c_step_run(long steps, int integ, double dt) {
    double t0 = now();
    if (integ == 0 && steps > 0) {            /* the block's opening kick + drift */
        for (long i = 0; i < n; i++)
            for (int c = 0; c < 2; c++) { v[2*i+c] += 0.5 * dt * a[2*i+c]; x[2*i+c] += dt * v[2*i+c]; }
    }
    for (long s = 0; s < steps; s++) {
        double power = 0.0;
        #pragma omp parallel for reduction(+:power) schedule(static)
        for (long r = 0; r < nr; r++) {
            int i = ri[r], j = rj[r];
            double dx = x[2*j] - x[2*i], dy = x[2*j+1] - x[2*i+1];
            double len = sqrt(dx * dx + dy * dy), inv = 1.0 / len;
            double ex = dx * inv, ey = dy * inv;
            double eps = (len - L0[r]) * invL0[r];
            double el = eps - ep[r];
            if (el > et[r]) ep[r] = eps - et[r];
            else if (el < -ec[r]) ep[r] = eps + ec[r];
            double F = EA[r] * (eps - ep[r]);
            double vrel = (v[2*j] - v[2*i]) * ex + (v[2*j+1] - v[2*i+1]) * ey;
            double Fd = C[r] * vrel;
            power += Fd * vrel;
            fv[2*r] = (F + Fd) * ex;
            fv[2*r+1] = (F + Fd) * ey;
        }
        c_step_dissipated += power * dt;
        int last = s == steps - 1;
        #pragma omp parallel for schedule(static)
        for (long i = 0; i < n; i++) {
            double f[2] = {fext[2*i], fext[2*i+1]};
            for (int r = rb[i]; r < rb[i+1]; r++) { f[0] += fv[2*r]; f[1] += fv[2*r+1]; }
            for (int k = es[i]; k < es[i+1]; k++) { f[0] -= fv[2*ae[k]]; f[1] -= fv[2*ae[k]+1]; }
            for (int c = 0; c < 2; c++) {
                double ac = 0.0, vc = v[2*i+c];
                if (fixed[2*i+c]) vc = 0.0; else ac = f[c] * inv_m[i];
                a[2*i+c] = ac;
                if (integ == 0) {
                    vc += 0.5 * dt * ac;
                    if (!last) { vc += 0.5 * dt * ac; x[2*i+c] += dt * vc; }
                } else if (integ == 1) {
                    x[2*i+c] += dt * vc + 0.5 * dt * dt * ac;
                    vc += dt * ac;
                } else {
                    vc += dt * ac;
                    x[2*i+c] += dt * vc;
                }
                v[2*i+c] = vc;
            }
        }
    }
    return (now() - t0) / (steps > 0 ? steps : 1);
}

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
