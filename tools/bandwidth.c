/* Memory bandwidth probe (fpm bench): STREAM's copy and triad on OMP_NUM_THREADS threads.

   copy  c[i] = a[i]            16 bytes per element (one read, one write)
   triad a[i] = b[i] + s * c[i]   24 bytes per element (two reads, one write)
   counted as STREAM counts them (the write-allocate read of the destination is not counted),
   on arrays of N doubles each, N large enough to be far outside the caches (default 2^25:
   256 MiB per array). The best of REPS repetitions (STREAM's rule: the fastest shows what the
   memory can do; the slower ones show the machine's other work).

   usage: bandwidth [N [REPS]]      prints: copy_GBps triad_GBps threads N */
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#ifdef _OPENMP
#include <omp.h>
#endif

static double now(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

int main(int argc, char **argv) {
    long n = argc > 1 ? atol(argv[1]) : 1L << 25;
    int reps = argc > 2 ? atoi(argv[2]) : 10;
    double *a = malloc(8 * n), *b = malloc(8 * n), *c = malloc(8 * n);
    if (!a || !b || !c || n <= 0 || reps <= 0) { fprintf(stderr, "bandwidth: cannot allocate\n"); return 2; }
    int threads = 1;
    #pragma omp parallel for schedule(static)       /* first touch by the thread that uses it */
    for (long i = 0; i < n; i++) { a[i] = 1.0; b[i] = 2.0; c[i] = 0.0; }
#ifdef _OPENMP
    threads = omp_get_max_threads();
#endif
    double best_copy = 1e30, best_triad = 1e30, s = 3.0;
    for (int k = 0; k < reps; k++) {
        double t0 = now();
        #pragma omp parallel for schedule(static)
        for (long i = 0; i < n; i++) c[i] = a[i];
        double t1 = now();
        #pragma omp parallel for schedule(static)
        for (long i = 0; i < n; i++) a[i] = b[i] + s * c[i];
        double t2 = now();
        if (t1 - t0 < best_copy) best_copy = t1 - t0;
        if (t2 - t1 < best_triad) best_triad = t2 - t1;
    }
    double check = a[n / 2] + c[n / 3];           /* keeps the loops from being optimised away */
    printf("%.3f %.3f %d %ld %.1f\n", 16.0 * n / best_copy / 1e9, 24.0 * n / best_triad / 1e9,
           threads, n, check);
    return 0;
}
