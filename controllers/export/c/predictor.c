/* The delay predictor every non-tabulated controller acts through
 * (controllers/estimation/latency.py, step for step): the observation predicted at the
 * estimated delay by the nominal vehicle (RK4), and the commands shaped so that the rotors
 * respond as the target ones. */

/* ---- rotations (quad_env/sim/rotations.py) ---------------------------------------------- */
static void quat_mul(const real p[4], const real q[4], real out[4]) {
    real o0 = p[0] * q[0] - p[1] * q[1] - p[2] * q[2] - p[3] * q[3];
    real o1 = p[0] * q[1] + p[1] * q[0] + p[2] * q[3] - p[3] * q[2];
    real o2 = p[0] * q[2] - p[1] * q[3] + p[2] * q[0] + p[3] * q[1];
    real o3 = p[0] * q[3] + p[1] * q[2] - p[2] * q[1] + p[3] * q[0];
    out[0] = o0; out[1] = o1; out[2] = o2; out[3] = o3;
}

static void quat_conj(const real q[4], real out[4]) {
    out[0] = q[0]; out[1] = -q[1]; out[2] = -q[2]; out[3] = -q[3];
}

static void quat_exp(const real v[3], real out[4]) {
    real angle = R_SQRT(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    real half = (real)0.5 * angle;
    real k = angle < (real)1e-8 ? (real)0.5 - angle * angle / (real)48.0 : R_SIN(half) / angle;
    out[0] = R_COS(half); out[1] = k * v[0]; out[2] = k * v[1]; out[3] = k * v[2];
}

static void quat_log(const real qin[4], real out[3]) {
    real q[4];
    real sgn = qin[0] < 0 ? (real)-1.0 : (real)1.0;
    for (int i = 0; i < 4; i++) q[i] = sgn * qin[i];
    real s = R_SQRT(q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    real k = s < (real)1e-12 ? (real)2.0 / q[0] : (real)2.0 * R_ATAN2(s, q[0]) / s;
    out[0] = k * q[1]; out[1] = k * q[2]; out[2] = k * q[3];
}

static void quat_to_matrix(const real q[4], real r[3][3]) {
    real w = q[0], x = q[1], y = q[2], z = q[3];
    r[0][0] = 1 - 2 * (y * y + z * z); r[0][1] = 2 * (x * y - w * z); r[0][2] = 2 * (x * z + w * y);
    r[1][0] = 2 * (x * y + w * z); r[1][1] = 1 - 2 * (x * x + z * z); r[1][2] = 2 * (y * z - w * x);
    r[2][0] = 2 * (x * z - w * y); r[2][1] = 2 * (y * z + w * x); r[2][2] = 1 - 2 * (x * x + y * y);
}

/* ---- the nominal vehicle, RK4 (quad_env/sim/_kernel.py: still air, no faults) ---------- */
enum { SP = 0, SV = 3, SQ = 6, SW = 10, SR = 13, NS = 17 };

static void rhs(const real x[NS], const real u[4], real inv_tau, real out[NS]) {
    real s1 = x[SR] * x[SR], s2 = x[SR + 1] * x[SR + 1], s3 = x[SR + 2] * x[SR + 2],
         s4 = x[SR + 3] * x[SR + 3];
    real f = PREFIX_KT * (s1 + s2 + s3 + s4);
    real gx = PREFIX_KT * PREFIX_L * (s1 + s2 - s3 - s4);
    real gy = PREFIX_KT * PREFIX_L * (-s1 + s2 + s3 - s4);
    real gz = PREFIX_KC * (-s1 + s2 - s3 + s4);
    real spin = x[SR] + x[SR + 1] + x[SR + 2] + x[SR + 3];
    real d_xy = PREFIX_DRAG_XY + PREFIX_ROTOR_DRAG_XY * spin;
    real d_z = PREFIX_DRAG_Z + PREFIX_ROTOR_DRAG_Z * spin;
    real r[3][3];
    quat_to_matrix(&x[SQ], r);
    real vx = x[SV], vy = x[SV + 1], vz = x[SV + 2];
    real bx = d_xy * (r[0][0] * vx + r[1][0] * vy + r[2][0] * vz);
    real by = d_xy * (r[0][1] * vx + r[1][1] * vy + r[2][1] * vz);
    real bz = d_z * (r[0][2] * vx + r[1][2] * vy + r[2][2] * vz);
    real wx = x[SW], wy = x[SW + 1], wz = x[SW + 2];
    real hx = PREFIX_IX * wx, hy = PREFIX_IY * wy, hz = PREFIX_IZ * wz;
    real qw = x[SQ], qx = x[SQ + 1], qy = x[SQ + 2], qz = x[SQ + 3];
    out[SP] = vx; out[SP + 1] = vy; out[SP + 2] = vz;
    out[SV] = (f * r[0][2] - (r[0][0] * bx + r[0][1] * by + r[0][2] * bz)) / PREFIX_MASS;
    out[SV + 1] = (f * r[1][2] - (r[1][0] * bx + r[1][1] * by + r[1][2] * bz)) / PREFIX_MASS;
    out[SV + 2] = (f * r[2][2] - (r[2][0] * bx + r[2][1] * by + r[2][2] * bz)) / PREFIX_MASS - PREFIX_G;
    out[SQ] = (real)0.5 * (-qx * wx - qy * wy - qz * wz);
    out[SQ + 1] = (real)0.5 * (qw * wx + qy * wz - qz * wy);
    out[SQ + 2] = (real)0.5 * (qw * wy - qx * wz + qz * wx);
    out[SQ + 3] = (real)0.5 * (qw * wz + qx * wy - qy * wx);
    out[SW] = ((hy * wz - hz * wy) + gx) / PREFIX_IX;
    out[SW + 1] = ((hz * wx - hx * wz) + gy) / PREFIX_IY;
    out[SW + 2] = ((hx * wy - hy * wx) + gz) / PREFIX_IZ;
    for (int j = 0; j < 4; j++) out[SR + j] = (u[j] - x[SR + j]) * inv_tau;
}

static void integrate(real x[NS], const real u[4], real tau, int substeps) {
    real h = (real)PREFIX_TS / (real)substeps, inv_tau = (real)1.0 / tau;
    real k[NS], a[NS], t[NS];
    for (int s = 0; s < substeps; s++) {
        rhs(x, u, inv_tau, k);
        for (int j = 0; j < NS; j++) { a[j] = k[j]; t[j] = x[j] + (real)0.5 * h * k[j]; }
        rhs(t, u, inv_tau, k);
        for (int j = 0; j < NS; j++) { a[j] += 2 * k[j]; t[j] = x[j] + (real)0.5 * h * k[j]; }
        rhs(t, u, inv_tau, k);
        for (int j = 0; j < NS; j++) { a[j] += 2 * k[j]; t[j] = x[j] + h * k[j]; }
        rhs(t, u, inv_tau, k);
        for (int j = 0; j < NS; j++) x[j] = x[j] + (h / (real)6.0) * (a[j] + k[j]);
        real n = R_SQRT(x[SQ] * x[SQ] + x[SQ + 1] * x[SQ + 1] + x[SQ + 2] * x[SQ + 2] + x[SQ + 3] * x[SQ + 3]);
        for (int j = 0; j < 4; j++) x[SQ + j] /= n;
    }
}

/* the observation predicted `delay` periods ahead (controllers/estimation/latency.py) */
static void predict_ahead(real obs[N_OBS], const PREFIX_state *st) {
    const int d = st->delay;
    real x[NS];
    for (int j = 0; j < 3; j++) {
        x[SP + j] = get(obs, PREFIX_F_POS + j, PREFIX_S_POS);
        x[SV + j] = get(obs, PREFIX_F_VEL + j, PREFIX_S_VEL);
        x[SW + j] = get(obs, PREFIX_F_OMEGA + j, PREFIX_S_OMEGA);
    }
    for (int j = 0; j < 4; j++) {
        x[SQ + j] = get(obs, PREFIX_F_Q + j, PREFIX_S_Q);
        x[SR + j] = get(obs, PREFIX_F_ROTOR + j, PREFIX_S_ROTOR) * PREFIX_OMEGA_MAX;
    }
    real b = clampr(st->response, (real)1e-6, (real)(1 - 1e-9));
    real tau = maxr(-(real)PREFIX_TS / R_LOG1P(-b), (real)PREFIX_MIN_TAU);
    int substeps = (int)R_CEIL((real)PREFIX_TS / tau - (real)(PREFIX_DOUBLE ? 1e-9 : 1e-6));
    if (substeps < 2) substeps = 2;
    for (int s = 0; s < d; s++) {
        real u[4];
        for (int j = 0; j < 4; j++) u[j] = st->sent[d - s][j] * PREFIX_OMEGA_MAX;
        integrate(x, u, tau, substeps);
    }
    real t = (real)d * (real)PREFIX_TS;
    real rate_ref[3], accel_ref[3], q_ref[4], turn[3], dq[4];
    for (int j = 0; j < 3; j++) {
        rate_ref[j] = get(obs, PREFIX_F_OMEGA_REF + j, PREFIX_S_OMEGA_REF);
        accel_ref[j] = get(obs, PREFIX_F_DOMEGA_REF + j, PREFIX_S_DOMEGA_REF);
        turn[j] = rate_ref[j] * t + (real)0.5 * accel_ref[j] * t * t;
    }
    for (int j = 0; j < 4; j++) q_ref[j] = get(obs, PREFIX_F_Q_REF + j, PREFIX_S_Q_REF);
    quat_exp(turn, dq);
    quat_mul(q_ref, dq, q_ref);
    real z_ref = get(obs, PREFIX_F_Z_REF, PREFIX_S_Z_REF);
    real vz_ref = get(obs, PREFIX_F_VZ_REF, PREFIX_S_VZ_REF);
    real az_ref = get(obs, PREFIX_F_AZ_REF, PREFIX_S_AZ_REF);
    real qc[4], qe[4], err[3];
    quat_conj(q_ref, qc);
    quat_mul(qc, &x[SQ], qe);
    quat_log(qe, err);
    for (int j = 0; j < 3; j++) {
        put(obs, PREFIX_F_POS + j, PREFIX_S_POS, x[SP + j]);
        put(obs, PREFIX_F_VEL + j, PREFIX_S_VEL, x[SV + j]);
        put(obs, PREFIX_F_OMEGA + j, PREFIX_S_OMEGA, x[SW + j]);
        put(obs, PREFIX_F_ROT_ERR + j, PREFIX_S_ROT_ERR, err[j]);
        put(obs, PREFIX_F_OMEGA_REF + j, PREFIX_S_OMEGA_REF, rate_ref[j] + accel_ref[j] * t);
    }
    for (int j = 0; j < 4; j++) {
        put(obs, PREFIX_F_Q + j, PREFIX_S_Q, x[SQ + j]);
        put(obs, PREFIX_F_ROTOR + j, PREFIX_S_ROTOR, x[SR + j] / PREFIX_OMEGA_MAX);
        put(obs, PREFIX_F_Q_REF + j, PREFIX_S_Q_REF, q_ref[j]);
    }
    put(obs, PREFIX_F_Z_REF, PREFIX_S_Z_REF, z_ref + vz_ref * t + (real)0.5 * az_ref * t * t);
    put(obs, PREFIX_F_VZ_REF, PREFIX_S_VZ_REF, vz_ref + az_ref * t);
}

/* ---- the predictor's steps of a decision (DelayPredictor.observe, .send) --------------- */
static void predictor_reset(PREFIX_state *st) {
    st->response = PREFIX_B_MODEL;
    for (int d = 0; d <= MAXD; d++)
        for (int j = 0; j < 4; j++) st->sent[d][j] = PREFIX_HOVER_RATIO;
}

/* the observation to decide on: updates the estimate, predicts at the delay found */
static void predictor_observe(PREFIX_state *st, const PREFIX_real observation[N_OBS], real obs[N_OBS]) {
    real rotor[4];
    memcpy(obs, observation, N_OBS * sizeof *obs);
    for (int j = 0; j < 4; j++) rotor[j] = get(obs, PREFIX_F_ROTOR + j, PREFIX_S_ROTOR);
    if (PREFIX_OBSERVER && st->has_prev) observer_update(st, rotor);
    memcpy(st->rotor_prev, rotor, sizeof rotor);
    st->has_prev = 1;
    for (int d = MAXD; d > 0; d--) memcpy(st->sent[d], st->sent[d - 1], sizeof st->sent[d]);
    if (PREFIX_OBSERVER && PREFIX_COMPENSATE_DELAY && st->delay > 0) predict_ahead(obs, st);
}

/* the commands sent for the controller's actions raw (decided on obs), recorded */
static void predictor_send(PREFIX_state *st, const real obs[N_OBS], const real raw[4], PREFIX_real action[4]) {
    real ratio = (real)PREFIX_B_TARGET / st->response;
    if (!PREFIX_SLOW_FASTER && ratio < 1) ratio = 1;
    for (int j = 0; j < 4; j++) {
        /* the controller's command is an env action, single precision (as in Python) */
        real c = clampr(((real)(float)raw[j] + 1) / 2, 0, 1);
        if (PREFIX_OBSERVER && ratio != 1) {
            real r = get(obs, PREFIX_F_ROTOR + j, PREFIX_S_ROTOR);
            c = clampr(r + ratio * (c - r), 0, 1);
        }
        st->sent[0][j] = c;
        action[j] = 2 * c - 1;
    }
}

