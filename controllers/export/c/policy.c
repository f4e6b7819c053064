/* A learned policy (a PPO / A2C multilayer perceptron of Stable-Baselines3): the observation
 * normalised as in training, the network's mean action, clipped to [-1, 1]
 * (controllers/sb3.py, step for step); its tables are above. */

static void policy_forward(const real obs[N_OBS], real out[4]) {
    real a[PREFIX_MAX_WIDTH], b[PREFIX_MAX_WIDTH];
    for (int i = 0; i < N_OBS; i++) {
        real x = PREFIX_HIDDEN[i] ? (real)0 : (obs[i] - PREFIX_MEAN[i]) / PREFIX_STD[i];
        a[i] = PREFIX_CLIPPED ? clampr(x, -(real)PREFIX_CLIP, (real)PREFIX_CLIP) : x;
    }
    real *in = a, *next = b;
    for (int l = 0; l < PREFIX_N_LAYERS; l++) {
        const int rows = PREFIX_OUT[l], cols = PREFIX_IN[l];
        const real *w = PREFIX_WEIGHTS[l], *bias = PREFIX_BIASES[l];
        for (int r = 0; r < rows; r++) {
            real sum = 0;
            for (int c = 0; c < cols; c++) sum += w[r * cols + c] * in[c];
            sum += bias[r];
            if (PREFIX_ACTIVATION[l] == 1) sum = R_TANH(sum);
            else if (PREFIX_ACTIVATION[l] == 2) sum = sum > 0 ? sum : 0;
            next[r] = sum;
        }
        real *t = in; in = next; next = t;
    }
    for (int j = 0; j < 4; j++) out[j] = clampr(in[j], -1, 1);
}

void PREFIX_reset(PREFIX_state *st) {
    memset(st, 0, sizeof *st);
    predictor_reset(st);
}

void PREFIX_decide(const PREFIX_real observation[PREFIX_OBS_DIM], PREFIX_state *st,
                   PREFIX_real action[4]) {
    real obs[N_OBS], raw[4];
    predictor_observe(st, observation, obs);
    policy_forward(obs, raw);
    predictor_send(st, obs, raw, action);
}
