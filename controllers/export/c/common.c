/* A controller of quad-attitude exported by `python -m controllers.export` for one vehicle
 * whose constants are in the header. Portable C99: only <math.h>, no dynamic allocation;
 * every quantity in the header's PREFIX_real (float by default).
 *
 * This part, shared by every controller: the observation's fields and the rotors' lag and the
 * loop's delay estimated online from the measured rotor speeds
 * (controllers/estimation/motor_lag.py, step for step). */
#include <math.h>
#include <string.h>

#include "PREFIX.h"

typedef PREFIX_real real;

#if PREFIX_DOUBLE
#define R_SQRT sqrt
#define R_SIN sin
#define R_COS cos
#define R_ATAN2 atan2
#define R_LOG1P log1p
#define R_CEIL ceil
#define R_FABS fabs
#define R_TANH tanh
#else /* single precision throughout: no double arithmetic on a single-precision FPU */
#define R_SQRT sqrtf
#define R_SIN sinf
#define R_COS cosf
#define R_ATAN2 atan2f
#define R_LOG1P log1pf
#define R_CEIL ceilf
#define R_FABS fabsf
#define R_TANH tanhf
#endif

#define N_OBS PREFIX_OBS_DIM
#define MAXD PREFIX_MAX_DELAY

static real clampr(real x, real lo, real hi) { return x < lo ? lo : (x > hi ? hi : x); }
static real maxr(real a, real b) { return a > b ? a : b; }
static real minr(real a, real b) { return a < b ? a : b; }

/* ---- the observation (quad_env/sim/observation.py): stored = physical / scale ------------ */
static real get(const real *obs, int at, real scale) { return obs[at] * scale; }
static void put(real *obs, int at, real scale, real value) { obs[at] = value / scale; }

/* ---- the motor-lag and delay observer (controllers/estimation/motor_lag.py) ------------- */
static void observer_update(PREFIX_state *st, const real r_now[4]) {
    real squares = 0;
    for (int j = 0; j < 4; j++) squares += (r_now[j] - st->rotor_prev[j]) * (r_now[j] - st->rotor_prev[j]);
    st->squares = PREFIX_FORGETTING * st->squares + squares;
    int current = st->delay;
    int best = -1;
    real best_residual = 0, current_residual = -1;
    for (int d = 0; d <= MAXD; d++) {
        real num = 0, den = 0;
        for (int j = 0; j < 4; j++) {
            real gap = st->sent[d][j] - st->rotor_prev[j];
            num += (r_now[j] - st->rotor_prev[j]) * gap;
            den += gap * gap;
        }
        st->num[d] = PREFIX_FORGETTING * st->num[d] + num;
        st->den[d] = PREFIX_FORGETTING * st->den[d] + den;
        if (st->den[d] > PREFIX_EXCITATION && st->num[d] > 0) {
            real residual = st->squares - st->num[d] * st->num[d] / st->den[d];
            if (d == current) current_residual = residual;
            if (best < 0 || residual < best_residual) { best = d; best_residual = residual; }
        }
    }
    if (best < 0 || current_residual < 0) return; /* too little excitation: keep b̂ and d̂ */
    if (best_residual < PREFIX_SWITCH_RATIO * current_residual) current = best;
    st->delay = current;
    real b = minr(1, maxr((real)0.05, st->num[current] / st->den[current]));
    real bm = PREFIX_B_MODEL;
    st->response = R_FABS(b - bm) < PREFIX_RESPONSE_TOLERANCE * bm ? bm : b;
}
