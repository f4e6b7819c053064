/* The classical attitude laws (geometric: Lee, Leok and McClamroch, CDC 2010; pid: a
 * quaternion-P / rate-PID cascade), their altitude loop and the air-mode mixer inverse of
 * eq. (2): controllers/{classical,geometric,pid,mixer}.py, step for step. */

static void cross(const real a[3], const real b[3], real out[3]) {
    real o0 = a[1] * b[2] - a[2] * b[1];
    real o1 = a[2] * b[0] - a[0] * b[2];
    real o2 = a[0] * b[1] - a[1] * b[0];
    out[0] = o0; out[1] = o1; out[2] = o2;
}

static real norm3(const real v[3]) { return R_SQRT(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]); }

/* ---- the braking curve (controllers/classical.py: BrakingLimit) ------------------------- */
static void braking_limit(const real rate[3], real angle, real out[3]) {
    static const real alpha_axis[3] = {PREFIX_ALPHA_X, PREFIX_ALPHA_Y, PREFIX_ALPHA_Z};
    real speed = norm3(rate), safe = maxr(speed, (real)1e-12), reach = 0;
    for (int j = 0; j < 3; j++) reach = maxr(reach, R_FABS(rate[j] / safe) / alpha_axis[j]);
    real alpha = reach > 0 ? (real)1.0 / reach : (real)PREFIX_ALPHA_MIN;
    real lag = alpha * (real)PREFIX_BRAKE_DELAY;
    real cap = R_SQRT(2 * alpha * angle + lag * lag) - lag;
    real scale = minr(1, cap / safe);
    for (int j = 0; j < 3; j++) out[j] = rate[j] * scale;
}

/* ---- the mixer inverse with air-mode saturation (controllers/mixer.py) ------------------ */
static int mix(const real wrench[4], real action[4]) {
    static const real inv[4][4] = PREFIX_MIXER_INVERSE;
    const real s_max = (real)PREFIX_OMEGA_MAX * (real)PREFIX_OMEGA_MAX;
    real s_torque[4], lo = 0, hi = 0, tmax = -INFINITY, tmin = INFINITY;
    for (int i = 0; i < 4; i++) {
        s_torque[i] = inv[i][1] * wrench[1] + inv[i][2] * wrench[2] + inv[i][3] * wrench[3];
        tmax = maxr(tmax, s_torque[i]);
        tmin = minr(tmin, s_torque[i]);
    }
    real c = wrench[0] / (4 * (real)PREFIX_KT);
    lo = -tmin;
    hi = s_max - tmax;
    int fits = lo <= hi + (real)1e-12 * s_max;
    real span = tmax - tmin;
    real scale = fits ? (real)1.0 : s_max / maxr(span, s_max);
    real c_new = fits ? clampr(c, lo, maxr(lo, hi)) : scale * lo;
    for (int i = 0; i < 4; i++) {
        real s = clampr(c_new + scale * s_torque[i], 0, s_max);
        action[i] = 2 * R_SQRT(s) / (real)PREFIX_OMEGA_MAX - 1;
    }
    return (!fits) || R_FABS(c_new - c) > (real)1e-9 * s_max;
}

/* ---- the altitude loop (controllers/classical.py: AltitudeLoop) ------------------------- */
static real altitude_thrust(PREFIX_state *st, const real *obs, real cos_tilt) {
    real z = get(obs, PREFIX_F_POS + 2, PREFIX_S_POS), vz = get(obs, PREFIX_F_VEL + 2, PREFIX_S_VEL);
    real z_ref = get(obs, PREFIX_F_Z_REF, PREFIX_S_Z_REF);
    real vz_ref = get(obs, PREFIX_F_VZ_REF, PREFIX_S_VZ_REF);
    real az_ref = get(obs, PREFIX_F_AZ_REF, PREFIX_S_AZ_REF);
    real thrust_ref = get(obs, PREFIX_F_THRUST_REF, PREFIX_S_THRUST_REF);
    const real w = PREFIX_ALT_W, zeta = PREFIX_ALT_ZETA, cos_min = PREFIX_ALT_COS_MIN;
    real err = z_ref - z;
    int advance = !st->saturated && cos_tilt >= cos_min && R_FABS(err) <= PREFIX_ALT_BAND;
    if (advance) st->z_integral += err * (real)PREFIX_TS;
    st->z_integral = clampr(st->z_integral, -PREFIX_ALT_INTEGRAL_LIMIT, PREFIX_ALT_INTEGRAL_LIMIT);
    real k_i = PREFIX_ALT_INTEGRAL * w * w * w;
    real accel = w * w * err + 2 * zeta * w * (vz_ref - vz) + k_i * st->z_integral;
    int upright = cos_tilt >= cos_min;
    real gain = upright ? (real)1.0 / maxr(cos_tilt, cos_min) : maxr(cos_tilt, 0) / (cos_min * cos_min);
    int planned = thrust_ref > 0;
    real vertical = (real)PREFIX_MASS * (accel + (planned ? (real)0.0 : (real)PREFIX_G + az_ref));
    real f = (planned ? thrust_ref : (real)0.0) + vertical * gain;
    return clampr(f, (real)PREFIX_ALT_F_MIN, (real)PREFIX_MAX_THRUST);
}

/* ---- the attitude laws ------------------------------------------------------------------ */
typedef struct {
    real rot[3][3], rot_ref[3][3], rate[3], rate_d[3], accel_d[3], q[4], q_ref[4];
} measured;

static void read_measured(const real *obs, measured *m) {
    real nq = 0, nr = 0, rate_ref[3], accel_ref[3];
    for (int j = 0; j < 4; j++) {
        m->q[j] = get(obs, PREFIX_F_Q + j, PREFIX_S_Q);
        m->q_ref[j] = get(obs, PREFIX_F_Q_REF + j, PREFIX_S_Q_REF);
        nq += m->q[j] * m->q[j];
        nr += m->q_ref[j] * m->q_ref[j];
    }
    nq = R_SQRT(nq); nr = R_SQRT(nr);
    for (int j = 0; j < 4; j++) { m->q[j] /= nq; m->q_ref[j] /= nr; }
    quat_to_matrix(m->q, m->rot);
    quat_to_matrix(m->q_ref, m->rot_ref);
    for (int j = 0; j < 3; j++) {
        m->rate[j] = get(obs, PREFIX_F_OMEGA + j, PREFIX_S_OMEGA);
        rate_ref[j] = get(obs, PREFIX_F_OMEGA_REF + j, PREFIX_S_OMEGA_REF);
        accel_ref[j] = get(obs, PREFIX_F_DOMEGA_REF + j, PREFIX_S_DOMEGA_REF);
    }
    /* the reference rates seen from the body: Rᵀ R_d Ω_d and Rᵀ R_d Ω̇_d */
    for (int i = 0; i < 3; i++) {
        m->rate_d[i] = 0; m->accel_d[i] = 0;
        for (int k = 0; k < 3; k++) {
            real rel = 0;
            for (int j = 0; j < 3; j++) rel += m->rot[j][i] * m->rot_ref[j][k];
            m->rate_d[i] += rel * rate_ref[k];
            m->accel_d[i] += rel * accel_ref[k];
        }
    }
}

static const real inertia[3] = {PREFIX_IX, PREFIX_IY, PREFIX_IZ};

#if PREFIX_LAW_GEOMETRIC
static void attitude_torque(PREFIX_state *st, const measured *m, real torque[3]) {
    (void)st;
    real qc[4], qe[4], e_r[3], e_w[3], cmd[3], rate_c[3], jw[3], gyro[3], wd[3];
    quat_conj(m->q_ref, qc);
    quat_mul(qc, m->q, qe);
    quat_log(qe, e_r);
    const real k_r = PREFIX_OMEGA_N * PREFIX_OMEGA_N, k_w = 2 * PREFIX_DAMPING * PREFIX_OMEGA_N;
    for (int j = 0; j < 3; j++) {
        e_w[j] = m->rate[j] - m->rate_d[j];
        cmd[j] = -(k_r / k_w) * e_r[j];
        jw[j] = inertia[j] * m->rate[j];
    }
    braking_limit(cmd, norm3(e_r), rate_c);
    cross(m->rate, jw, gyro);
    cross(m->rate, m->rate_d, wd);
    for (int j = 0; j < 3; j++) {
        real feedback = inertia[j] * (k_w * (rate_c[j] - e_w[j]));
        real feed_forward = -inertia[j] * (wd[j] - m->accel_d[j]);
        torque[j] = feedback + gyro[j] + feed_forward;
    }
}
#else
static void attitude_torque(PREFIX_state *st, const measured *m, real torque[3]) {
    real qc[4], qe[4], vec[3], cmd[3], limited[3], jw[3], gyro[3];
    quat_conj(m->q, qc);
    quat_mul(qc, m->q_ref, qe);
    real sign = qe[0] < 0 ? (real)-1.0 : (real)1.0;
    for (int j = 0; j < 3; j++) vec[j] = sign * qe[j + 1];
    real angle = 2 * R_ATAN2(norm3(vec), R_FABS(qe[0]));
    for (int j = 0; j < 3; j++) cmd[j] = (real)PREFIX_K_Q * 2 * vec[j];
    braking_limit(cmd, angle, limited);
    for (int j = 0; j < 3; j++) {
        real err = m->rate_d[j] + limited[j] - m->rate[j];
        real derivative = st->has_last_rate ? (m->rate[j] - st->last_rate[j]) / (real)PREFIX_TS : 0;
        st->last_rate[j] = m->rate[j];
        int hold = st->saturated || R_FABS(err) > PREFIX_PID_BAND;
        if (!hold) st->rate_integral[j] += err * (real)PREFIX_TS;
        st->rate_integral[j] = clampr(st->rate_integral[j], -PREFIX_PID_INTEGRAL_LIMIT, PREFIX_PID_INTEGRAL_LIMIT);
        real normalised = PREFIX_K_P * err + PREFIX_K_I * st->rate_integral[j] - PREFIX_K_D * derivative + m->accel_d[j];
        torque[j] = inertia[j] * normalised;
        jw[j] = inertia[j] * m->rate[j];
    }
    st->has_last_rate = 1;
    cross(m->rate, jw, gyro);
    for (int j = 0; j < 3; j++) torque[j] += gyro[j];
}
#endif

/* ---- the entry points ------------------------------------------------------------------- */
void PREFIX_reset(PREFIX_state *st) {
    memset(st, 0, sizeof *st);
    predictor_reset(st);
}

void PREFIX_decide(const PREFIX_real observation[PREFIX_OBS_DIM], PREFIX_state *st,
                   PREFIX_real action[4]) {
    real obs[N_OBS], wrench[4], raw[4];
    predictor_observe(st, observation, obs);
    measured m;
    read_measured(obs, &m);
    wrench[0] = altitude_thrust(st, obs, m.rot[2][2]);
    attitude_torque(st, &m, &wrench[1]);
    st->saturated = mix(wrench, raw);
    predictor_send(st, obs, raw, action);
}
