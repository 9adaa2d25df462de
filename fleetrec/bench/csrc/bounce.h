/* The two C yardsticks of `fleetrec bench sim` (bounce.c): one signature, so one declaration.
 *
 * `grid` is the yardstick's pose region (1 = the centre may be there) for `fleetrec_c_run`, and the
 * numba kernel's grid (bit 0 the pose region, bit 1 no probe can leave it) for
 * `fleetrec_c_run_same`. fleetrec/bench/sim_c.py calls both through ctypes with the same argument
 * list; docs/results/sim/harness.c includes this header to call them from C.
 */
#ifndef FLEETREC_BOUNCE_H
#define FLEETREC_BOUNCE_H

#include <stdint.h>

#define FLEETREC_C_RUN_PARAMS                                                                      \
    const uint8_t *grid, int64_t width, const int64_t *disk, int64_t n_disk,                       \
        const int64_t *edge_ptr, const int64_t *edge, double x, double y, double th,               \
        int64_t n_states, const int64_t *kinds, const double *v_or_v0, const double *drive_w,      \
        int64_t n_timers, const int64_t *timer_ticks, const int64_t *trans_ptr,                    \
        const int64_t *trans_to, int64_t n_events, int64_t initial, int64_t n_bumps,               \
        const double *probe_cos, const double *probe_sin, double probe_dist, double v_max,         \
        double w_max, double spiral_speed, double dt, int64_t n_ticks, uint64_t rng,               \
        uint8_t *covered, int64_t n_cells, int64_t *event_counts, int64_t *n_trans_out

/* One run of n_ticks ticks: stamps `covered` (n_cells bytes), adds to `event_counts`, writes the
 * transitions to *n_trans_out and returns the covered cells. */
typedef int64_t fleetrec_c_run_fn(FLEETREC_C_RUN_PARAMS);

fleetrec_c_run_fn fleetrec_c_run;      /* the yardstick: the whole work on every tick */
fleetrec_c_run_fn fleetrec_c_run_same; /* simulator/kernel.py's algorithm line for line */

#endif
