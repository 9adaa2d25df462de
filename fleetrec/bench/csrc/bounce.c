/* The C yardsticks of `fleetrec bench sim`: the simulator's kernel for one run, in plain C.
 *
 * Two functions, both of SPEC's model (the exact unicycle arc, collision as one lookup in the pose
 * region, three bump probes, timers, the candidate set of the fired events, xorshift64* for the
 * pick, leading-edge coverage stamping with precomputed flat offsets), compiled with the system's
 * gcc -O3 when the benchmark runs and called through ctypes, so that the C and numba figures are
 * measured side by side. Given the same inputs both return the same coverage, events and
 * transitions as the numba kernel (the benchmark checks it on every run).
 *
 * - `fleetrec_c_run`, the yardstick of issue 15: every tick does the whole work (motion,
 *   collision, the three probes, every timer, a test per stamped cell); its grid is the pose
 *   region (1 = the centre may be there).
 * - `fleetrec_c_run_same`: simulator/kernel.py's algorithm line for line (its grid has bit 1 set
 *   where no probe can leave the region, stamping stores without a test and counts at the end,
 *   timers counted in bulk when a state is left), to tell the language from the algorithm.
 */
#include <math.h>
#include <stdint.h>
#include <string.h>

#define MAX_STATES 64

static inline double next_uniform(uint64_t *state) {
    uint64_t x = *state;
    x ^= x >> 12;
    x ^= x << 25;
    x ^= x >> 27;
    *state = x;
    return (double)((x * 0x2545F4914F6CDD1DULL) >> 11) * (1.0 / 9007199254740992.0);
}

int64_t fleetrec_c_run(
    const uint8_t *fits, int64_t width, const int64_t *disk, int64_t n_disk,
    const int64_t *edge_ptr, const int64_t *edge, double x, double y, double th,
    int64_t n_states, const int64_t *kinds, const double *v_or_v0, const double *drive_w,
    int64_t n_timers, const int64_t *timer_ticks, const int64_t *trans_ptr,
    const int64_t *trans_to, int64_t n_events, int64_t initial, int64_t n_bumps,
    const double *probe_cos, const double *probe_sin, double probe_dist, double v_max,
    double w_max, double spiral_speed, double dt, int64_t n_ticks, uint64_t rng,
    uint8_t *covered, int64_t n_cells, int64_t *event_counts, int64_t *n_trans_out) {
    int64_t mark[MAX_STATES], cand[MAX_STATES];
    memset(mark, 0, sizeof mark);
    memset(covered, 0, (size_t)n_cells);
    int64_t stamp = 1, n_cov = 0, n_trans = 0, in_state = 0, s = initial;
    int64_t cx = (int64_t)x, cy = (int64_t)y, cell = cy * width + cx;
    for (int64_t k = 0; k < n_disk; k++) {
        int64_t c = cell + disk[k];
        if (!covered[c]) { covered[c] = 1; n_cov++; }
    }
    double ch = cos(th), sh = sin(th);
    for (int64_t tick = 0; tick < n_ticks; tick++) {
        double v, w;
        if (kinds[s] == 0) {
            v = v_or_v0[s] * v_max;
            w = drive_w[s] * w_max;
        } else {
            v = spiral_speed * v_max;
            w = v_or_v0[s] / sqrt((double)in_state * dt + 1.0);
            if (w > w_max) w = w_max; else if (w < -w_max) w = -w_max;
        }
        double nx, ny;
        if (w != 0.0) {
            double th1 = th + w * dt;
            double s1 = sin(th1), c1 = cos(th1);
            if (fabs(w) > 1e-12) {
                double r = v / w;
                nx = x + r * (s1 - sh);
                ny = y - r * (c1 - ch);
            } else {
                nx = x + v * dt * ch;
                ny = y + v * dt * sh;
            }
            if (th1 > M_PI) { th1 -= 2.0 * M_PI; s1 = sin(th1); c1 = cos(th1); }
            else if (th1 <= -M_PI) { th1 += 2.0 * M_PI; s1 = sin(th1); c1 = cos(th1); }
            th = th1; sh = s1; ch = c1;
        } else {
            nx = x + v * dt * ch;
            ny = y + v * dt * sh;
        }
        int64_t ncx = (int64_t)nx, ncy = (int64_t)ny, ncell = ncy * width + ncx;
        int collided = 0;
        if (ncell == cell) {
            x = nx; y = ny;
        } else if (fits[ncell]) {
            int64_t dx = ncx - cx, dy = ncy - cy;
            x = nx; y = ny; cx = ncx; cy = ncy; cell = ncell;
            const int64_t *off; int64_t n_off;
            if (dx >= -1 && dx <= 1 && dy >= -1 && dy <= 1) {
                int64_t m = (dy + 1) * 3 + (dx + 1);
                off = edge + edge_ptr[m]; n_off = edge_ptr[m + 1] - edge_ptr[m];
            } else {
                off = disk; n_off = n_disk;
            }
            for (int64_t k = 0; k < n_off; k++) {
                int64_t c = cell + off[k];
                if (!covered[c]) { covered[c] = 1; n_cov++; }
            }
        } else {
            collided = 1;
        }
        in_state++;
        stamp++;
        int64_t n_cand = 0, base = s * n_events;
#define FIRE(e)                                                         \
        do {                                                            \
            event_counts[e]++;                                          \
            for (int64_t k = trans_ptr[base + (e)]; k < trans_ptr[base + (e) + 1]; k++) { \
                int64_t t = trans_to[k];                                \
                if (mark[t] != stamp) { mark[t] = stamp; cand[n_cand++] = t; } \
            }                                                           \
        } while (0)
        if (collided) FIRE(0);
        for (int64_t b = 0; b < n_bumps; b++) {
            double dc = ch * probe_cos[b] - sh * probe_sin[b];
            double ds = sh * probe_cos[b] + ch * probe_sin[b];
            int64_t px = (int64_t)(x + probe_dist * dc), py = (int64_t)(y + probe_dist * ds);
            if (!fits[py * width + px]) FIRE(1 + b);
        }
        for (int64_t j = 0; j < n_timers; j++)
            if (in_state >= timer_ticks[j]) FIRE(1 + n_bumps + j);
        if (n_cand > 0) {
            int64_t pick = (int64_t)(next_uniform(&rng) * (double)n_cand);
            if (pick >= n_cand) pick = n_cand - 1;
            s = cand[pick];
            in_state = 0;
            n_trans++;
        }
    }
    (void)n_states;
    *n_trans_out = n_trans;
    return n_cov;
}

int64_t fleetrec_c_run_same(
    const uint8_t *grid, int64_t width, const int64_t *disk, int64_t n_disk,
    const int64_t *edge_ptr, const int64_t *edge, double x, double y, double th,
    int64_t n_states, const int64_t *kinds, const double *v_or_v0, const double *drive_w,
    int64_t n_timers, const int64_t *timer_ticks, const int64_t *trans_ptr,
    const int64_t *trans_to, int64_t n_events, int64_t initial, int64_t n_bumps,
    const double *probe_cos, const double *probe_sin, double probe_dist, double v_max,
    double w_max, double spiral_speed, double dt, int64_t n_ticks, uint64_t rng,
    uint8_t *covered, int64_t n_cells, int64_t *event_counts, int64_t *n_trans_out) {
    int64_t mark[MAX_STATES], cand[MAX_STATES], wake[MAX_STATES];
    const int64_t timer0 = 1 + n_bumps;
    memset(mark, 0, sizeof mark);
    memset(covered, 0, (size_t)n_cells);
    for (int64_t q = 0; q < n_states; q++) {
        wake[q] = n_ticks + 1;
        for (int64_t j = 0; j < n_timers; j++) {
            int64_t e = q * n_events + timer0 + j;
            if (trans_ptr[e + 1] > trans_ptr[e] && timer_ticks[j] < wake[q]) wake[q] = timer_ticks[j];
        }
    }
    int64_t stamp = 1, n_trans = 0, in_state = 0, s = initial;
    int64_t cx = (int64_t)x, cy = (int64_t)y, cell = cy * width + cx;
    for (int64_t k = 0; k < n_disk; k++) covered[cell + disk[k]] = 1;
    double ch = cos(th), sh = sin(th);
    int spiral = kinds[s] != 0;
    double v = spiral ? spiral_speed * v_max : v_or_v0[s] * v_max;
    double w = spiral ? 0.0 : drive_w[s] * w_max;
    int64_t wake_s = wake[s];
    for (int64_t tick = 0; tick < n_ticks; tick++) {
        if (spiral) {
            w = v_or_v0[s] / sqrt((double)in_state * dt + 1.0);
            if (w > w_max) w = w_max; else if (w < -w_max) w = -w_max;
        }
        double nx, ny;
        if (w != 0.0) {
            double th1 = th + w * dt;
            double s1 = sin(th1), c1 = cos(th1);
            if (fabs(w) > 1e-12) {
                double r = v / w;
                nx = x + r * (s1 - sh);
                ny = y - r * (c1 - ch);
            } else {
                nx = x + v * dt * ch;
                ny = y + v * dt * sh;
            }
            if (th1 > M_PI) { th1 -= 2.0 * M_PI; s1 = sin(th1); c1 = cos(th1); }
            else if (th1 <= -M_PI) { th1 += 2.0 * M_PI; s1 = sin(th1); c1 = cos(th1); }
            th = th1; sh = s1; ch = c1;
        } else {
            nx = x + v * dt * ch;
            ny = y + v * dt * sh;
        }
        int64_t ncx = (int64_t)nx, ncy = (int64_t)ny, ncell = ncy * width + ncx;
        int collided = 0;
        if (ncell == cell) {
            x = nx; y = ny;
        } else if (grid[ncell] & 1) {
            int64_t dx = ncx - cx, dy = ncy - cy;
            x = nx; y = ny; cx = ncx; cy = ncy; cell = ncell;
            const int64_t *off; int64_t n_off;
            if (dx >= -1 && dx <= 1 && dy >= -1 && dy <= 1) {
                int64_t m = (dy + 1) * 3 + (dx + 1);
                off = edge + edge_ptr[m]; n_off = edge_ptr[m + 1] - edge_ptr[m];
            } else {
                off = disk; n_off = n_disk;
            }
            for (int64_t k = 0; k < n_off; k++) covered[cell + off[k]] = 1;
        } else {
            collided = 1;
        }
        in_state++;
        stamp++;
        int64_t n_cand = 0, base = s * n_events;
#define ADD(e)                                                          \
        do {                                                            \
            for (int64_t k = trans_ptr[base + (e)]; k < trans_ptr[base + (e) + 1]; k++) { \
                int64_t t = trans_to[k];                                \
                if (mark[t] != stamp) { mark[t] = stamp; cand[n_cand++] = t; } \
            }                                                           \
        } while (0)
        if (collided) { event_counts[0]++; ADD(0); }
        if (!(grid[cell] & 2)) {
            for (int64_t b = 0; b < n_bumps; b++) {
                double dc = ch * probe_cos[b] - sh * probe_sin[b];
                double ds = sh * probe_cos[b] + ch * probe_sin[b];
                int64_t px = (int64_t)(x + probe_dist * dc), py = (int64_t)(y + probe_dist * ds);
                if (!(grid[py * width + px] & 1)) { event_counts[1 + b]++; ADD(1 + b); }
            }
        }
        if (n_cand > 0 || in_state >= wake_s)
            for (int64_t j = 0; j < n_timers; j++)
                if (in_state >= timer_ticks[j]) ADD(timer0 + j);
        if (n_cand > 0) {
            for (int64_t j = 0; j < n_timers; j++)
                if (in_state >= timer_ticks[j]) event_counts[timer0 + j] += in_state - timer_ticks[j] + 1;
            int64_t pick = (int64_t)(next_uniform(&rng) * (double)n_cand);
            if (pick >= n_cand) pick = n_cand - 1;
            s = cand[pick];
            in_state = 0;
            n_trans++;
            spiral = kinds[s] != 0;
            v = spiral ? spiral_speed * v_max : v_or_v0[s] * v_max;
            w = spiral ? 0.0 : drive_w[s] * w_max;
            wake_s = wake[s];
        }
    }
    for (int64_t j = 0; j < n_timers; j++)
        if (in_state >= timer_ticks[j]) event_counts[timer0 + j] += in_state - timer_ticks[j] + 1;
    int64_t n_cov = 0;
    for (int64_t k = 0; k < n_cells; k++) n_cov += covered[k];
    *n_trans_out = n_trans;
    return n_cov;
}
