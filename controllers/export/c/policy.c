/* A learned policy (a PPO / A2C multilayer perceptron of Stable-Baselines3): the observation,
 * followed by its memory of the last PREFIX_STEPS actions and body rates (controllers/history.py),
 * normalised as in training, the network's mean action, clipped to [-1, 1]
 * (controllers/sb3.py, step for step); its tables are above. */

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
            real sum = 0;
            for (int c = 0; c < cols; c++) sum += w[r * cols + c] * x[c];
            sum += bias[r];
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
 * then its last body rates. The first decision of an episode starts the memory at a steady
 * state: every past action the one that holds the measured rotor speeds, every past rate the
 * current one (controllers.history.History.start). */
static void policy_input(PREFIX_state *st, const real obs[N_OBS], real in[PREFIX_N_IN]) {
    for (int i = 0; i < N_OBS; i++) in[i] = PREFIX_HIDDEN[i] ? (real)0 : obs[i];
    if (st->starting) {
        for (int k = 0; k < PREFIX_STEPS; k++) {
            for (int j = 0; j < 4; j++)
                st->past_action[k][j] = clampr(2 * in[PREFIX_F_ROTOR + j] - 1, -1, 1);
            for (int j = 0; j < 3; j++) st->past_rate[k][j] = in[PREFIX_F_OMEGA + j];
        }
        st->starting = 0;
    }
    for (int k = 0; k < PREFIX_STEPS; k++) {
        for (int j = 0; j < 4; j++) in[N_OBS + 4 * k + j] = st->past_action[k][j];
        for (int j = 0; j < 3; j++) in[N_OBS + 4 * PREFIX_STEPS + 3 * k + j] = st->past_rate[k][j];
    }
}

/* The decision just taken, remembered: its action (clipped) and the rates it was taken at. */
static void policy_remember(PREFIX_state *st, const real in[PREFIX_N_IN], const real raw[4]) {
    for (int k = PREFIX_STEPS - 1; k > 0; k--) {
        for (int j = 0; j < 4; j++) st->past_action[k][j] = st->past_action[k - 1][j];
        for (int j = 0; j < 3; j++) st->past_rate[k][j] = st->past_rate[k - 1][j];
    }
    if (PREFIX_STEPS > 0) {
        for (int j = 0; j < 4; j++) st->past_action[0][j] = raw[j];
        for (int j = 0; j < 3; j++) st->past_rate[0][j] = in[PREFIX_F_OMEGA + j];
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
