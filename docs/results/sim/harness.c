/* callgrind harness of fleetrec/csrc/bounce.c: ./h KIND [same] runs moving machine KIND (0 bouncer,
 * 1 backoff, 2 spiral) of `bench sim` once, on the yardstick or (with a second argument) on
 * fleetrec_c_run_same. inputs.h is written by gen_harness.py (profile.md). */
#include <stdio.h>
#include <stdint.h>
#include <stdlib.h>
#include "inputs.h"
int64_t fleetrec_c_run(
    const uint8_t *fits, int64_t width, const int64_t *disk, int64_t n_disk,
    const int64_t *edge_ptr, const int64_t *edge, double x, double y, double th,
    int64_t n_states, const int64_t *kinds, const double *v_or_v0, const double *drive_w,
    int64_t n_timers, const int64_t *timer_ticks, const int64_t *trans_ptr,
    const int64_t *trans_to, int64_t n_events, int64_t initial, int64_t n_bumps,
    const double *probe_cos, const double *probe_sin, double probe_dist, double v_max,
    double w_max, double spiral_speed, double dt, int64_t n_ticks, uint64_t rng,
    uint8_t *covered, int64_t n_cells, int64_t *event_counts, int64_t *n_trans_out);
int64_t fleetrec_c_run_same(
    const uint8_t *fits, int64_t width, const int64_t *disk, int64_t n_disk,
    const int64_t *edge_ptr, const int64_t *edge, double x, double y, double th,
    int64_t n_states, const int64_t *kinds, const double *v_or_v0, const double *drive_w,
    int64_t n_timers, const int64_t *timer_ticks, const int64_t *trans_ptr,
    const int64_t *trans_to, int64_t n_events, int64_t initial, int64_t n_bumps,
    const double *probe_cos, const double *probe_sin, double probe_dist, double v_max,
    double w_max, double spiral_speed, double dt, int64_t n_ticks, uint64_t rng,
    uint8_t *covered, int64_t n_cells, int64_t *event_counts, int64_t *n_trans_out);
static uint8_t covered[NCELLS];
int main(int argc, char **argv) {
    int which = argc > 1 ? atoi(argv[1]) : 0; int same = argc > 2;
    int64_t ev[16] = {0}, nt = 0, nc = 0;
#define RUN(i) nc = same ? fleetrec_c_run_same(GRID, WIDTH, DISK, NDISK, EDGE_PTR, EDGE, START##i[0], START##i[1], START##i[2], \
      META##i[0], KINDS##i, VV##i, DW##i, META##i[1], TT##i, TP##i, TO##i, META##i[2], META##i[3], 3, PCOS, PSIN, \
      PROBE_DIST, VMAX, WMAX, SPIRAL, DT, NTICKS, RNG##i, covered, NCELLS, ev, &nt) : fleetrec_c_run(FITS, WIDTH, DISK, NDISK, EDGE_PTR, EDGE, START##i[0], START##i[1], START##i[2], \
      META##i[0], KINDS##i, VV##i, DW##i, META##i[1], TT##i, TP##i, TO##i, META##i[2], META##i[3], 3, PCOS, PSIN, \
      PROBE_DIST, VMAX, WMAX, SPIRAL, DT, NTICKS, RNG##i, covered, NCELLS, ev, &nt)
    if (which == 0) RUN(0); else if (which == 1) RUN(1); else RUN(2);
    printf("cov %lld trans %lld ev", (long long)nc, (long long)nt);
    for (int k = 0; k < 8; k++) printf(" %lld", (long long)ev[k]);
    printf("\n");
    return 0;
}
