/* A learned policy (a PPO / A2C multilayer perceptron of Stable-Baselines3): the observation,
 * followed by its memory of the last PREFIX_STEPS actions and readings of the observation's
 * entries PREFIX_SEEN (the body rates, or more: controllers/history.py), then the
 * PREFIX_N_GIVEN entries of the vehicle it is given (controllers/given.py; constants),
 * normalised as in training, the network's mean action, clipped to [-1, 1]
 * (controllers/sb3.py, step for step); its tables are above. */

/* s += a b: fused where the FPU has it (the Cortex-M4F's VFMA, one instruction), else a
 * product and a sum */
#if defined(__ARM_FEATURE_FMA) && !PREFIX_DOUBLE
#define MAC(s, a, b) ((s) = fmaf((a), (b), (s)))
#else
#define MAC(s, a, b) ((s) += (a) * (b))
#endif

static void policy_forward(const real in[PREFIX_N_IN], real out[4]) {
    real a[PREFIX_MAX_WIDTH], b[PREFIX_MAX_WIDTH];
    for (int i = 0; i < PREFIX_N_IN; i++) {
        real x = PREFIX_HIDDEN[i] ? (real)0 : (in[i] - PREFIX_MEAN[i]) / PREFIX_STD[i];
        a[i] = PREFIX_CLIPPED ? clampr(x, -(real)PREFIX_CLIP, (real)PREFIX_CLIP) : x;
    }
    real *x = a, *next = b;
    for (int l = 0; l < PREFIX_N_LAYERS; l++) {
        const int rows = PREFIX_OUT[l], cols = PREFIX_IN[l];
        const real *w = PREFIX_WEIGHTS[l], *bias = PREFIX_BIASES[l];
        for (int r = 0; r < rows; r++) {
            const real *wr = w + r * cols;
            real s0 = 0, s1 = 0, s2 = 0, s3 = 0; /* four sums: no wait on the last product */
            int c = 0;
            for (; c + 4 <= cols; c += 4) {
                MAC(s0, wr[c], x[c]);
                MAC(s1, wr[c + 1], x[c + 1]);
                MAC(s2, wr[c + 2], x[c + 2]);
                MAC(s3, wr[c + 3], x[c + 3]);
            }
            for (; c < cols; c++) MAC(s0, wr[c], x[c]);
            real sum = (s0 + s1) + (s2 + s3) + bias[r];
            if (PREFIX_ACTIVATION[l] == 1) sum = R_TANH(sum);
            else if (PREFIX_ACTIVATION[l] == 2) sum = sum > 0 ? sum : 0;
            next[r] = sum;
        }
        real *t = x; x = next; next = t;
    }
    for (int j = 0; j < 4; j++) out[j] = clampr(x[j], -1, 1);
}

void PREFIX_reset(PREFIX_state *st) {
    memset(st, 0, sizeof *st);
    predictor_reset(st);
    st->starting = 1;
}

/* The policy's input: the observation (hidden entries zero), its last actions, newest first,
 * then its last readings, one row of PREFIX_N_SEEN per step, then the vehicle given. The first
 * decision of an episode starts the memory at a steady state: every past action the one that
 * holds the measured rotor speeds, every past reading the current one
 * (controllers.history.History.start). */
static void policy_input(PREFIX_state *st, const real obs[N_OBS], real in[PREFIX_N_IN]) {
    for (int i = 0; i < N_OBS; i++) in[i] = PREFIX_HIDDEN[i] ? (real)0 : obs[i];
    if (st->starting) {
        for (int k = 0; k < PREFIX_STEPS; k++) {
            for (int j = 0; j < 4; j++)
                st->past_action[k][j] = clampr(2 * in[PREFIX_F_ROTOR + j] - 1, -1, 1);
            for (int j = 0; j < PREFIX_N_SEEN; j++) st->past_seen[k][j] = in[PREFIX_SEEN[j]];
        }
        st->starting = 0;
    }
    for (int k = 0; k < PREFIX_STEPS; k++) {
        for (int j = 0; j < 4; j++) in[N_OBS + 4 * k + j] = st->past_action[k][j];
        for (int j = 0; j < PREFIX_N_SEEN; j++)
            in[N_OBS + 4 * PREFIX_STEPS + PREFIX_N_SEEN * k + j] = st->past_seen[k][j];
    }
    for (int j = 0; j < PREFIX_N_GIVEN; j++)
        in[N_OBS + (4 + PREFIX_N_SEEN) * PREFIX_STEPS + j] = PREFIX_GIVEN[j];
}

/* The decision just taken, remembered: its action (clipped) and the readings it was taken at. */
static void policy_remember(PREFIX_state *st, const real in[PREFIX_N_IN], const real raw[4]) {
    for (int k = PREFIX_STEPS - 1; k > 0; k--) {
        for (int j = 0; j < 4; j++) st->past_action[k][j] = st->past_action[k - 1][j];
        for (int j = 0; j < PREFIX_N_SEEN; j++) st->past_seen[k][j] = st->past_seen[k - 1][j];
    }
    if (PREFIX_STEPS > 0) {
        for (int j = 0; j < 4; j++) st->past_action[0][j] = raw[j];
        for (int j = 0; j < PREFIX_N_SEEN; j++) st->past_seen[0][j] = in[PREFIX_SEEN[j]];
    }
}

void PREFIX_decide(const PREFIX_real observation[PREFIX_OBS_DIM], PREFIX_state *st,
                   PREFIX_real action[4]) {
    real obs[N_OBS], in[PREFIX_N_IN], raw[4];
    predictor_observe(st, observation, obs);
    policy_input(st, obs, in);
    policy_forward(in, raw);
    policy_remember(st, in, raw);
    predictor_send(st, obs, raw, action);
}
