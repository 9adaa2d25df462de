/* The C yardsticks of `fleetrec bench sim`: the simulator's kernel for one run, in plain C.
 *
 * Two functions, both of SPEC's model (the exact unicycle arc, collision as one lookup in the pose
 * region, three bump probes, timers, the candidate set of the fired events, xorshift64* for the
 * pick, leading-edge coverage stamping with precomputed flat offsets), compiled with the system's
 * gcc -O3 when the benchmark runs and called through ctypes, so that the C and numba figures are
 * measured side by side. Given the same inputs both return the same coverage, events and
 * transitions as the numba kernel (the benchmark checks it on every run). Their signature is
 * declared once, in bounce.h.
 *
 * - `fleetrec_c_run`, the yardstick of issue 15: every tick does the whole work (motion,
 *   collision, the three probes, every timer, a test per stamped cell); its grid is the pose
 *   region (1 = the centre may be there).
 * - `fleetrec_c_run_same`: simulator/kernel.py's algorithm line for line (its grid has bit 1 set
 *   where no probe can leave the region, stamping stores without a test and counts at the end,
 *   timers counted in bulk when a state is left), to tell the language from the algorithm.
 *
 * What the two share (the model's pieces, not the algorithms' choices) is in the static inline
 * helpers below; gcc -O3 inlines them, so each function compiles as if written out.
 */
#include "bounce.h"

#include <math.h>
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

/* The next state: one of the n_cand candidates, uniformly. */
static inline int64_t pick_state(uint64_t *rng, const int64_t *cand, int64_t n_cand) {
    int64_t pick = (int64_t)(next_uniform(rng) * (double)n_cand);
    if (pick >= n_cand) pick = n_cand - 1;
    return cand[pick];
}

/* A spiral's turn rate: v0 falling with the time in the state, within the top turn rate. */
static inline double spiral_w(double v0, int64_t in_state, double dt, double w_max) {
    double w = v0 / sqrt((double)in_state * dt + 1.0);
    if (w > w_max) w = w_max; else if (w < -w_max) w = -w_max;
    return w;
}

/* The flat offsets the disk gains when the centre cell moves by (dx, dy): the leading edge of a
 * unit move, the whole disk on a longer jump. */
static inline const int64_t *gained(int64_t dx, int64_t dy, const int64_t *disk, int64_t n_disk,
                                    const int64_t *edge_ptr, const int64_t *edge, int64_t *n_off) {
    if (dx >= -1 && dx <= 1 && dy >= -1 && dy <= 1) {
        int64_t m = (dy + 1) * 3 + (dx + 1);
        *n_off = edge_ptr[m + 1] - edge_ptr[m];
        return edge + edge_ptr[m];
    }
    *n_off = n_disk;
    return disk;
}

/* The pose: the centre (x, y) in cells, the heading and its carried sine and cosine, the centre
 * cell. */
typedef struct {
    double x, y, th, sh, ch;
    int64_t cx, cy, cell;
} pose_t;

static inline pose_t start_pose(double x, double y, double th, int64_t width) {
    pose_t p = {x, y, th, sin(th), cos(th), (int64_t)x, (int64_t)y, 0};
    p.cell = p.cy * width + p.cx;
    return p;
}

/* One tick of the exact unicycle arc at (v, w); the translation is made only if the new centre
 * cell is in the pose region (bit 0 of grid), the heading turns anyway (a tick that does not turn
 * costs no trigonometry). Returns 1 on a collision, else 0; *n_off offsets *off are the cells the
 * disk gains (0 of them when the centre cell stays). */
static inline int step(pose_t *p, double v, double w, double dt, const uint8_t *grid,
                       int64_t width, const int64_t *disk, int64_t n_disk,
                       const int64_t *edge_ptr, const int64_t *edge, const int64_t **off,
                       int64_t *n_off) {
    double nx, ny;
    if (w != 0.0) {
        double th1 = p->th + w * dt;
        double s1 = sin(th1), c1 = cos(th1);
        if (fabs(w) > 1e-12) {
            double r = v / w;
            nx = p->x + r * (s1 - p->sh);
            ny = p->y - r * (c1 - p->ch);
        } else {
            nx = p->x + v * dt * p->ch;
            ny = p->y + v * dt * p->sh;
        }
        if (th1 > M_PI) { th1 -= 2.0 * M_PI; s1 = sin(th1); c1 = cos(th1); }
        else if (th1 <= -M_PI) { th1 += 2.0 * M_PI; s1 = sin(th1); c1 = cos(th1); }
        p->th = th1; p->sh = s1; p->ch = c1;
    } else {
        nx = p->x + v * dt * p->ch;
        ny = p->y + v * dt * p->sh;
    }
    int64_t ncx = (int64_t)nx, ncy = (int64_t)ny, ncell = ncy * width + ncx;
    *n_off = 0;
    if (ncell == p->cell) {
        p->x = nx; p->y = ny;
    } else if (grid[ncell] & 1) {
        *off = gained(ncx - p->cx, ncy - p->cy, disk, n_disk, edge_ptr, edge, n_off);
        p->x = nx; p->y = ny; p->cx = ncx; p->cy = ncy; p->cell = ncell;
    } else {
        return 1;
    }
    return 0;
}

/* The cell of bump probe b from the centre (x, y) at the heading (ch, sh). */
static inline int64_t probe_cell(double x, double y, double ch, double sh, double pc, double ps,
                                 double probe_dist, int64_t width) {
    double dc = ch * pc - sh * ps, ds = sh * pc + ch * ps;
    int64_t px = (int64_t)(x + probe_dist * dc), py = (int64_t)(y + probe_dist * ds);
    return py * width + px;
}

/* Adds the targets of event slot e (state * n_events + event) to the candidate set, each state once
 * per tick (mark[t] == stamp: already in); returns the new number of candidates. */
static inline int64_t add_targets(const int64_t *trans_ptr, const int64_t *trans_to, int64_t e,
                                  int64_t *mark, int64_t stamp, int64_t *cand, int64_t n_cand) {
    for (int64_t k = trans_ptr[e]; k < trans_ptr[e + 1]; k++) {
        int64_t t = trans_to[k];
        if (mark[t] != stamp) { mark[t] = stamp; cand[n_cand++] = t; }
    }
    return n_cand;
}

/* Timer j fired on every tick of a stay of in_state ticks from its timer_ticks[j]-th on. */
static inline void count_timers(int64_t *event_counts, int64_t timer0, int64_t n_timers,
                                const int64_t *timer_ticks, int64_t in_state) {
    for (int64_t j = 0; j < n_timers; j++)
        if (in_state >= timer_ticks[j]) event_counts[timer0 + j] += in_state - timer_ticks[j] + 1;
}

int64_t fleetrec_c_run(FLEETREC_C_RUN_PARAMS) {
    int64_t mark[MAX_STATES], cand[MAX_STATES];
    memset(mark, 0, sizeof mark);
    memset(covered, 0, (size_t)n_cells);
    int64_t stamp = 1, n_cov = 0, n_trans = 0, in_state = 0, s = initial;
    pose_t p = start_pose(x, y, th, width);
    for (int64_t k = 0; k < n_disk; k++) {
        int64_t c = p.cell + disk[k];
        if (!covered[c]) { covered[c] = 1; n_cov++; }
    }
    for (int64_t tick = 0; tick < n_ticks; tick++) {
        double v, w;
        if (kinds[s] == 0) {
            v = v_or_v0[s] * v_max;
            w = drive_w[s] * w_max;
        } else {
            v = spiral_speed * v_max;
            w = spiral_w(v_or_v0[s], in_state, dt, w_max);
        }
        const int64_t *off; int64_t n_off;
        int collided = step(&p, v, w, dt, grid, width, disk, n_disk, edge_ptr, edge, &off, &n_off);
        for (int64_t k = 0; k < n_off; k++) {
            int64_t c = p.cell + off[k];
            if (!covered[c]) { covered[c] = 1; n_cov++; }
        }
        in_state++;
        stamp++;
        int64_t n_cand = 0, base = s * n_events;
#define FIRE(e)                                                                                 \
        do {                                                                                    \
            event_counts[e]++;                                                                  \
            n_cand = add_targets(trans_ptr, trans_to, base + (e), mark, stamp, cand, n_cand);   \
        } while (0)
        if (collided) FIRE(0);
        for (int64_t b = 0; b < n_bumps; b++)
            if (!grid[probe_cell(p.x, p.y, p.ch, p.sh, probe_cos[b], probe_sin[b], probe_dist, width)])
                FIRE(1 + b);
        for (int64_t j = 0; j < n_timers; j++)
            if (in_state >= timer_ticks[j]) FIRE(1 + n_bumps + j);
#undef FIRE
        if (n_cand > 0) {
            s = pick_state(&rng, cand, n_cand);
            in_state = 0;
            n_trans++;
        }
    }
    (void)n_states;
    *n_trans_out = n_trans;
    return n_cov;
}

int64_t fleetrec_c_run_same(FLEETREC_C_RUN_PARAMS) {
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
    pose_t p = start_pose(x, y, th, width);
    for (int64_t k = 0; k < n_disk; k++) covered[p.cell + disk[k]] = 1;
    int spiral = kinds[s] != 0;
    double v = spiral ? spiral_speed * v_max : v_or_v0[s] * v_max;
    double w = spiral ? 0.0 : drive_w[s] * w_max;
    int64_t wake_s = wake[s];
    for (int64_t tick = 0; tick < n_ticks; tick++) {
        if (spiral) w = spiral_w(v_or_v0[s], in_state, dt, w_max);
        const int64_t *off; int64_t n_off;
        int collided = step(&p, v, w, dt, grid, width, disk, n_disk, edge_ptr, edge, &off, &n_off);
        for (int64_t k = 0; k < n_off; k++) covered[p.cell + off[k]] = 1;
        in_state++;
        stamp++;
        int64_t n_cand = 0, base = s * n_events;
#define ADD(e) (n_cand = add_targets(trans_ptr, trans_to, base + (e), mark, stamp, cand, n_cand))
        if (collided) { event_counts[0]++; ADD(0); }
        if (!(grid[p.cell] & 2)) {
            for (int64_t b = 0; b < n_bumps; b++) {
                int64_t q = probe_cell(p.x, p.y, p.ch, p.sh, probe_cos[b], probe_sin[b], probe_dist, width);
                if (!(grid[q] & 1)) { event_counts[1 + b]++; ADD(1 + b); }
            }
        }
        if (n_cand > 0 || in_state >= wake_s)
            for (int64_t j = 0; j < n_timers; j++)
                if (in_state >= timer_ticks[j]) ADD(timer0 + j);
#undef ADD
        if (n_cand > 0) {
            count_timers(event_counts, timer0, n_timers, timer_ticks, in_state);
            s = pick_state(&rng, cand, n_cand);
            in_state = 0;
            n_trans++;
            spiral = kinds[s] != 0;
            v = spiral ? spiral_speed * v_max : v_or_v0[s] * v_max;
            w = spiral ? 0.0 : drive_w[s] * w_max;
            wake_s = wake[s];
        }
    }
    count_timers(event_counts, timer0, n_timers, timer_ticks, in_state);  /* the last stay's */
    int64_t n_cov = 0;
    for (int64_t k = 0; k < n_cells; k++) n_cov += covered[k];
    *n_trans_out = n_trans;
    return n_cov;
}
