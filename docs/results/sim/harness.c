/* callgrind harness of fleetrec/bench/csrc/bounce.c: ./h KIND [same] runs moving machine KIND (0
 * bouncer, 1 backoff, 2 spiral) of `bench sim` once, on the yardstick or (with a second argument)
 * on fleetrec_c_run_same. It declares nothing of its own: it includes the package's bounce.h and
 * is compiled with its bounce.c; inputs.h is written by gen_harness.py (profile.md has the commands). */
#include <stdio.h>
#include <stdlib.h>

#include "bounce.h"
#include "inputs.h"

static uint8_t covered[NCELLS];

int main(int argc, char **argv) {
    int which = argc > 1 ? atoi(argv[1]) : 0, same = argc > 2;
    fleetrec_c_run_fn *run = same ? fleetrec_c_run_same : fleetrec_c_run;
    const uint8_t *grid = same ? GRID : FITS;
    int64_t ev[16] = {0}, nt = 0, nc = 0;
#define RUN(i)                                                                                  \
    nc = run(grid, WIDTH, DISK, NDISK, EDGE_PTR, EDGE, START##i[0], START##i[1], START##i[2],   \
             META##i[0], KINDS##i, VV##i, DW##i, META##i[1], TT##i, TP##i, TO##i, META##i[2],   \
             META##i[3], 3, PCOS, PSIN, PROBE_DIST, VMAX, WMAX, SPIRAL, DT, NTICKS, RNG##i,     \
             covered, NCELLS, ev, &nt)
    if (which == 0) RUN(0); else if (which == 1) RUN(1); else RUN(2);
    printf("cov %lld trans %lld ev", (long long)nc, (long long)nt);
    for (int k = 0; k < 8; k++) printf(" %lld", (long long)ev[k]);
    printf("\n");
    return 0;
}
