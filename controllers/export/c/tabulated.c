/* The paper's tabulated one-step prediction-map controller (Figure 3): the map's tables read
 * on their Kuhn simplices, the simplex search of eq. (9), the error adaptation of eq. (10),
 * the internal references of eq. (7), the motor-lag observer and the delay compensation
 * through the map: controllers/tabulated/{kuhn,prediction_map,simplex_search,
 * error_adaptation,internal_reference,delay,controller}.py, step for step. The tables, the
 * functions that read their values and their grids come before this part. */

#define D 4         /* inputs u = (ω/ω_max)² */
#define M 4         /* outputs y = [Ω_{k+1}, v_z^{k+1}] */
#define NV (D + 1)  /* vertices of a simplex */
#define X_RATE 0
#define X_VZ 3
#define X_TILT 4
#define X_ROTOR 5
#define X_SIZE 9
/* The search's tolerances: Python's in double; in single precision, where rounding leaves
 * ~1e-7 of noise on every weight and step, the same tests at that scale (a weight of -1e-8
 * is a zero, a Newton step of 1e-7 has converged). */
#if PREFIX_DOUBLE
#define TOL 1e-10        /* a barycentric weight above -TOL counts as non-negative */
#define TOL_PIVOT 1e-13  /* a pivot below this share of the largest entry: singular */
#define TOL_STEP 1e-13   /* an active-set step below this has converged */
#define TOL_KKT 1e-12    /* a bound's multiplier below -TOL_KKT (scale + 1) is released */
#define TOL_BOX 1e-12    /* an input within this of a bound is on it */
#define TOL_OPTIMAL 1e-9 /* a face's point is the simplex's: no cosine below -TOL_OPTIMAL */
#else
#define TOL 1e-5f
#define TOL_PIVOT 1e-6f
#define TOL_STEP 1e-6f
#define TOL_KKT 1e-6f
#define TOL_BOX 1e-6f
#define TOL_OPTIMAL 1e-4f
#endif

/* What one evaluation of the outputs reads (outputs.py: Context): the measured outputs, ε̄
 * and the output weights W. */
typedef struct {
    real xs[X_SIZE], eps[4], weight[4];
} context;

/* ---- Kuhn interpolation (kuhn.py) ------------------------------------------------------- */
/* cell and fraction of x on one axis of n points, clamped (kuhn.py: locate, _axis) */
static void axis_of(real x, real lo, real step, int n, int *cell, real *frac) {
    real t = (x - lo) / step;
    int top = n - 1;
    if (!(t > 0)) t = 0; /* also catches NaN */
    else if (t > (real)top) t = (real)top;
    int c = (int)t;
    if (c > top - 1) c = top - 1;
    *cell = c;
    *frac = t - (real)c;
}

/* the axes by decreasing fractional part: the Kuhn simplex holding the point */
static void kuhn_sort(int d, const real *frac, int *perm) {
    for (int i = 0; i < d; i++) perm[i] = i;
    for (int i = 1; i < d; i++) {
        int k = perm[i], j = i - 1;
        while (j >= 0 && frac[perm[j]] < frac[k]) { perm[j + 1] = perm[j]; j--; }
        perm[j + 1] = k;
    }
}

static void locate(int d, const real *x, const real *lo, const real *step, const int *npts,
                   int *cell, real *frac, int *perm) {
    for (int i = 0; i < d; i++) axis_of(x[i], lo[i], step[i], npts[i], &cell[i], &frac[i]);
    kuhn_sort(d, frac, perm);
}

/* ---- Prediction M (prediction_map.py: map_outputs) -------------------------------------- */
/* What every read of the map at the same measured outputs shares: the cells and fractions
 * of the rate axes (their part of the rotation table's index, their Kuhn order), the tilt
 * and each rotor's speed, and the motors' effective inputs at the search's grid inputs
 * u = level / N (each computed on first use). */
typedef struct {
    int rate_perm[3], tilt_cell, rotor_cell[4];
    long rate_flat;
    real rate_frac[3], tilt_frac, rotor_frac[4];
    real ueff[4][PREFIX_DIVISIONS + 1];
    unsigned char have[4][PREFIX_DIVISIONS + 1];
} located;

/* Ω_{k+1} (3) from the rotation table at (Ω_k, Γ), the rate axes located once per decision:
 * the Kuhn order of the six axes (kuhn_sort's: by decreasing fraction, the lower axis first
 * on a tie) is the merge of the rate axes' order and the torque axes' */
static void rotation_read(const located *at, const real torque[3], real out[3]) {
    int perm[6], tperm[3], cell;
    real frac[6];
    long flat = at->rate_flat;
    for (int i = 0; i < 3; i++) {
        frac[i] = at->rate_frac[i];
        axis_of(torque[i], ROTATION_LO[3 + i], ROTATION_STEP[3 + i], ROTATION_NPTS[3 + i], &cell,
                &frac[3 + i]);
        flat += (long)cell * ROTATION_STRIDES[3 + i];
    }
    kuhn_sort(3, frac + 3, tperm);
    for (int n = 0, a = 0, b = 0; n < 6; n++) {
        if (b == 3 || (a < 3 && !(frac[at->rate_perm[a]] < frac[3 + tperm[b]])))
            perm[n] = at->rate_perm[a++];
        else
            perm[n] = 3 + tperm[b++];
    }
    real w = 1 - frac[perm[0]];
    real o0 = w * rotation_value(flat, 0), o1 = w * rotation_value(flat, 1),
         o2 = w * rotation_value(flat, 2);
    for (int j = 0; j < 6; j++) {
        int axis = perm[j];
        flat += ROTATION_STRIDES[axis];
        w = frac[axis] - (j + 1 < 6 ? frac[perm[j + 1]] : (real)0);
        o0 += w * rotation_value(flat, 0);
        o1 += w * rotation_value(flat, 1);
        o2 += w * rotation_value(flat, 2);
    }
    out[0] = o0;
    out[1] = o1;
    out[2] = o2;
}

/* a 2-D table with one output (kuhn.py: interp_2d) at (x0, x1), x0's cell and fraction
 * given: one function per table, reading its entries directly */
#define READ_2D(NAME, TABLE, value)                                                          \
    static real NAME(int c0, real f0, real x1) {                                             \
        int c1;                                                                              \
        real f1;                                                                             \
        axis_of(x1, TABLE##_LO[1], TABLE##_STEP[1], TABLE##_NPTS[1], &c1, &f1);              \
        const long s0 = TABLE##_STRIDES[0], s1 = TABLE##_STRIDES[1];                         \
        long flat = c0 * s0 + c1 * s1;                                                       \
        if (f0 >= f1)                                                                        \
            return (1 - f0) * value(flat) + (f0 - f1) * value(flat + s0)                     \
                   + f1 * value(flat + s0 + s1);                                             \
        return (1 - f1) * value(flat) + (f1 - f0) * value(flat + s1)                         \
               + f0 * value(flat + s0 + s1);                                                 \
    }
READ_2D(vertical_read, VERTICAL, vertical_value)
READ_2D(motor_read, MOTOR, motor_value)

/* the cell and fraction of the measured rate x on the rotation table's rate axis j. The
 * float build takes the fraction from the cell's lower point held as two floats (hi + lo):
 * (x - lo) / step rounds t (up to 10 with 11 points) to 1e-6 of a cell, and Ω_{k+1} moves
 * about a cell's width of rate per cell (13 rad/s for the paper's vehicle): 1e-5 rad/s on
 * every read. x - hi is exact there (Sterbenz) */
static void locate_rate(real x, int j, int *cell, real *frac) {
    axis_of(x, ROTATION_LO[j], ROTATION_STEP[j], ROTATION_NPTS[j], cell, frac);
#if !PREFIX_DOUBLE
    const real below = ROTATION_RATE_HI[j][*cell], above = ROTATION_RATE_HI[j][*cell + 1];
    if (x > below && x < above)
        *frac = minr(1, maxr(0, ((x - below) - ROTATION_RATE_LO[j][*cell]) / ROTATION_STEP[j]));
#endif
}

static void locate_outputs(const context *cx, located *at) {
    int cell;
    at->rate_flat = 0;
    for (int j = 0; j < 3; j++) {
        locate_rate(cx->xs[X_RATE + j], j, &cell, &at->rate_frac[j]);
        at->rate_flat += (long)cell * ROTATION_STRIDES[j];
    }
    kuhn_sort(3, at->rate_frac, at->rate_perm);
    axis_of(cx->xs[X_TILT], VERTICAL_LO[0], VERTICAL_STEP[0], VERTICAL_NPTS[0], &at->tilt_cell,
            &at->tilt_frac);
    for (int i = 0; i < 4; i++)
        axis_of(cx->xs[X_ROTOR + i], MOTOR_LO[0], MOTOR_STEP[0], MOTOR_NPTS[0],
                &at->rotor_cell[i], &at->rotor_frac[i]);
    memset(at->have, 0, sizeof at->have);
}

/* the mean (ω/ω_max)² rotor i delivers over the step for the command u */
static real effective_input(const located *at, int i, real u) {
    if (!PREFIX_USE_MOTOR) return u;
    return motor_read(at->rotor_cell[i], at->rotor_frac[i], u);
}

/* out ← W (P_y p(x_k, u) − ε̄) from the motors' effective inputs */
static void outputs_from(const context *cx, const located *at, const real ueff[4], real out[4]) {
    static const real wrench[4][4] = PREFIX_WRENCH;
    real wr[4], o3[3];
    for (int r = 0; r < 4; r++) {
        real s = 0;
        for (int i = 0; i < 4; i++) s += wrench[r][i] * ueff[i];
        wr[r] = s;
    }
    rotation_read(at, wr + 1, o3);
    real dvz = vertical_read(at->tilt_cell, at->tilt_frac, wr[0]);
    for (int j = 0; j < 3; j++) out[j] = cx->weight[j] * (o3[j] - cx->eps[j]);
    out[3] = cx->weight[3] * (cx->xs[X_VZ] + dvz - cx->eps[3]);
}

static void map_outputs(const context *cx, const real u[4], real out[4]) {
    located at;
    real ueff[4];
    locate_outputs(cx, &at);
    for (int i = 0; i < 4; i++) ueff[i] = effective_input(&at, i, u[i]);
    outputs_from(cx, &at, ueff, out);
}

/* ---- the simplex search of eq. (9) (simplex_search.py) ---------------------------------- */
static int gauss_solve(real a[4][4], real b[4], int n) {
    real scale = 0;
    for (int i = 0; i < n; i++)
        for (int j = 0; j < n; j++) scale = maxr(scale, R_FABS(a[i][j]));
    if (scale == 0) return 0;
    for (int col = 0; col < n; col++) {
        int best = col;
        for (int r = col + 1; r < n; r++)
            if (R_FABS(a[r][col]) > R_FABS(a[best][col])) best = r;
        if (R_FABS(a[best][col]) <= (real)TOL_PIVOT * scale) return 0;
        if (best != col) {
            for (int j = 0; j < n; j++) { real t = a[col][j]; a[col][j] = a[best][j]; a[best][j] = t; }
            real t = b[col]; b[col] = b[best]; b[best] = t;
        }
        for (int r = col + 1; r < n; r++) {
            real f = a[r][col] / a[col][col];
            if (f != 0) {
                for (int j = col; j < n; j++) a[r][j] -= f * a[col][j];
                b[r] -= f * b[col];
            }
        }
    }
    for (int col = n - 1; col >= 0; col--) {
        real s = b[col];
        for (int j = col + 1; j < n; j++) s -= a[col][j] * b[j];
        b[col] = s / a[col][col];
    }
    return 1;
}

/* lam of the face's other vertices <- rhs[:k], of its base <- 1 - their sum */
static void set_weights(const real rhs[4], const int *members, int k, real lam[NV]) {
    real total = 0;
    for (int c = 0; c < k; c++) { lam[members[c + 1]] = rhs[c]; total += rhs[c]; }
    lam[members[0]] = 1 - total;
}

/* least-squares barycentric weights of target on the affine hull of y[members[:count]] */
static int affine_weights(real y[NV][M], const int *members, int count, const real target[M],
                          real lam[NV], real mat[4][4], real rhs[4]) {
    for (int i = 0; i < NV; i++) lam[i] = 0;
    int base = members[0];
    if (count == 1) { lam[base] = 1; return 1; }
    int k = count - 1;
    if (k == M) {
        for (int r = 0; r < M; r++) {
            for (int c = 0; c < k; c++) mat[r][c] = y[members[c + 1]][r] - y[base][r];
            rhs[r] = target[r] - y[base][r];
        }
    } else { /* the normal equations of the edges from the base, each edge formed once */
        real edge[M][M], aim[M];
        for (int t = 0; t < M; t++) aim[t] = target[t] - y[base][t];
        for (int r = 0; r < k; r++)
            for (int t = 0; t < M; t++) edge[r][t] = y[members[r + 1]][t] - y[base][t];
        for (int r = 0; r < k; r++) {
            for (int c = r; c < k; c++) {
                real s = 0;
                for (int t = 0; t < M; t++) s += edge[r][t] * edge[c][t];
                mat[r][c] = mat[c][r] = s;
            }
            real s = 0;
            for (int t = 0; t < M; t++) s += edge[r][t] * aim[t];
            rhs[r] = s;
        }
    }
    if (!gauss_solve(mat, rhs, k)) return 0;
    set_weights(rhs, members, k, lam);
    return 1;
}

/* gram ← gainᵀ gain (D × D) and p ← gainᵀ v (simplex_search.py: _gram) */
static void gram_of_columns(real gain[M][D], const real v[M], real *gram, real *p) {
    for (int i = 0; i < D; i++) {
        real s = 0;
        for (int t = 0; t < M; t++) s += gain[t][i] * v[t];
        p[i] = s;
        for (int j = i; j < D; j++) {
            s = 0;
            for (int t = 0; t < M; t++) s += gain[t][i] * gain[t][j];
            gram[i * D + j] = s;
            gram[j * D + i] = s;
        }
    }
}

/* the nearest point of conv(y) to target over every face: the nearest of the faces whose
 * affine least-squares point has non-negative weights; its squared distance */
static real nearest_by_faces(real y[NV][M], const real target[M], real lam[NV],
                             real work[NV], int members[NV], real mat[4][4], real rhs[4]) {
    real best = INFINITY;
    for (int mask = 1; mask < (1 << NV); mask++) {
        int count = 0;
        for (int i = 0; i < NV; i++)
            if (mask & (1 << i)) members[count++] = i;
        if (!affine_weights(y, members, count, target, work, mat, rhs)) continue;
        int ok = 1;
        for (int i = 0; i < count; i++)
            if (work[members[i]] < -(real)TOL) ok = 0;
        if (!ok) continue;
        real dist = 0; /* directly, not from the Gram matrix: no cancellation near the target */
        for (int t = 0; t < M; t++) {
            real s = -target[t];
            for (int i = 0; i < count; i++) s += work[members[i]] * y[members[i]][t];
            dist += s * s;
        }
        if (dist < best) {
            best = dist;
            for (int i = 0; i < NV; i++) lam[i] = 0;
            for (int i = 0; i < count; i++) lam[members[i]] = maxr(work[members[i]], 0);
        }
    }
    return best;
}

/* the nearest point of conv(y) to target by Wolfe's method: from the vertex nearest to
 * target, add the vertex most against the way back, move to the face's affine minimiser or
 * toward it until a weight is zero and drop that vertex, until no vertex off the face is
 * nearer along the way; the squared distance, or -1 if rounding kept it from converging
 * (simplex_search.py: _nearest_by_wolfe) */
static real nearest_by_wolfe(real y[NV][M], const real target[M], real lam[NV],
                             real work[NV], int members[NV], real mat[4][4], real rhs[4]) {
    real point[M];
    int inside[NV] = {0}, first = 0, count = 1, stuck = 0;
    real near = INFINITY;
    for (int j = 0; j < NV; j++) {
        real dist = 0;
        for (int t = 0; t < M; t++) { real gap = y[j][t] - target[t]; dist += gap * gap; }
        if (dist < near) { near = dist; first = j; }
    }
    for (int i = 0; i < NV; i++) lam[i] = 0;
    lam[first] = 1;
    inside[first] = 1;
    for (int it = 0; it < 4 * NV; it++) {
        real dist = 0;
        for (int t = 0; t < M; t++) {
            real s = 0;
            for (int i = 0; i < NV; i++)
                if (inside[i]) s += lam[i] * y[i][t];
            point[t] = s;
            real gap = s - target[t];
            dist += gap * gap;
        }
        if (stuck) return dist;
        int worst = -1; /* the vertex off the face most against the way back to the target */
        real most = 0;
        for (int j = 0; j < NV; j++) {
            if (inside[j]) continue;
            real along = 0, edge = 0;
            for (int t = 0; t < M; t++) {
                real d = y[j][t] - point[t];
                along += d * (point[t] - target[t]);
                edge += d * d;
            }
            if (along < -(real)TOL_OPTIMAL * R_SQRT(edge * dist) && along < most) {
                most = along;
                worst = j;
            }
        }
        if (worst < 0) return dist;
        if (count > M) return -1; /* every vertex in and still not optimal: rounding */
        inside[worst] = 1;
        count++;
        for (;;) { /* the face's affine minimiser, or toward it until a weight is zero */
            int k = 0;
            for (int i = 0; i < NV; i++)
                if (inside[i]) members[k++] = i;
            int solved = affine_weights(y, members, count, target, work, mat, rhs);
            real theta = 1;
            int drop = -1;
            for (int i = 0; i < (solved ? count : 0); i++) {
                int j = members[i];
                if (work[j] < -(real)TOL && lam[j] - work[j] > 0) {
                    real reach = lam[j] / (lam[j] - work[j]);
                    if (reach < theta) { theta = reach; drop = j; }
                }
            }
            if (lam[worst] == 0 && (!solved || drop == worst)) { /* it leaves at once: rounding */
                inside[worst] = 0;
                count--;
                stuck = 1;
                break;
            }
            if (!solved) return -1;
            if (drop < 0) {
                for (int i = 0; i < count; i++) lam[members[i]] = work[members[i]];
                break;
            }
            for (int i = 0; i < count; i++) {
                int j = members[i];
                lam[j] += theta * (work[j] - lam[j]);
            }
            lam[drop] = 0;
            inside[drop] = 0;
            count--;
        }
    }
    return -1;
}

/* the point of conv(y) nearest to target: weights into lam, the distance (Wolfe's method,
 * every face should rounding keep it from converging). Each face is solved from its edges
 * (affine_weights): the vertices' Gram matrix would cancel |y|² down to the edges' size,
 * which float32 does not survive */
static real project_on_simplex(real y[NV][M], const real target[M], real lam[NV],
                               real work[NV], int members[NV], real mat[4][4], real rhs[4]) {
    real best = nearest_by_wolfe(y, target, lam, work, members, mat, rhs);
    if (best < 0) best = nearest_by_faces(y, target, lam, work, members, mat, rhs);
    real total = 0;
    for (int i = 0; i < NV; i++) { lam[i] = maxr(lam[i], 0); total += lam[i]; }
    for (int i = 0; i < NV; i++) lam[i] /= total;
    return R_SQRT(maxr(best, 0));
}

static long long key_of(const int base[D], const int perm[D]) {
    long long k = 0;
    for (int i = 0; i < D; i++) k = k * (PREFIX_DIVISIONS + 1) + base[i];
    for (int i = 0; i < D; i++) k = k * D + perm[i];
    return k;
}

static int seen(const long long *keys, int count, long long key) {
    for (int v = 0; v < count; v++)
        if (keys[v] == key) return 1;
    return 0;
}

/* the outputs at a vertex of the input grid, u = vertex / N, the motors' effective inputs
 * at its levels computed once per decision */
static void evaluate_vertex(const context *cx, located *at, const int vertex[D], real out[M]) {
    real ueff[D];
    for (int i = 0; i < D; i++) {
        int level = vertex[i];
        if (!at->have[i][level]) {
            at->ueff[i][level] = effective_input(at, i, (real)level / (real)PREFIX_DIVISIONS);
            at->have[i][level] = 1;
        }
        ueff[i] = at->ueff[i][level];
    }
    outputs_from(cx, at, ueff, out);
}

static void sort_by(int *order, int count, const real *weight) {
    for (int a = 1; a < count; a++) {
        int key = order[a], b = a - 1;
        while (b >= 0 && weight[order[b]] > weight[key]) { order[b + 1] = order[b]; b--; }
        order[b + 1] = key;
    }
}

/* Freudenthal pivot across the facet opposite vertex j (kuhn.py: pivot) */
static void pivot(int base[D], int perm[D], int j) {
    if (0 < j && j < D) {
        int t = perm[j - 1]; perm[j - 1] = perm[j]; perm[j] = t;
    } else if (j == 0) {
        int first = perm[0];
        base[first] += 1;
        for (int i = 0; i < D - 1; i++) perm[i] = perm[i + 1];
        perm[D - 1] = first;
    } else {
        int last = perm[D - 1];
        base[last] -= 1;
        for (int i = D - 1; i > 0; i--) perm[i] = perm[i - 1];
        perm[0] = last;
    }
}

static void simplex_vertices(const int base[D], const int perm[D], int out[NV][D]) {
    for (int i = 0; i < D; i++) out[0][i] = base[i];
    for (int j = 0; j < D; j++) {
        for (int i = 0; i < D; i++) out[j + 1][i] = out[j][i];
        out[j + 1][perm[j]] += 1;
    }
}

/* A walk's arrays (simplex_search.py: Walk). */
typedef struct {
    int base[D], perm[D], verts[NV][D];
    real y[NV][M], u[D];
    long long visited[PREFIX_MAX_READS + 1];
    located *at;
} walk;

/* pivot across the first candidate facet that stays in the box and is new; 1 if done */
static int move(const context *cx, const int *order, int n_cand, walk *w, int n_visited) {
    int new_base[D], new_perm[D], new_verts[NV][D];
    for (int c = 0; c < n_cand; c++) {
        int j = order[c];
        for (int i = 0; i < D; i++) { new_base[i] = w->base[i]; new_perm[i] = w->perm[i]; }
        pivot(new_base, new_perm, j);
        simplex_vertices(new_base, new_perm, new_verts);
        int inside = 1;
        for (int v = 0; v < NV; v++)
            for (int i = 0; i < D; i++)
                if (new_verts[v][i] < 0 || new_verts[v][i] > PREFIX_DIVISIONS) inside = 0;
        if (!inside) continue;
        long long key = key_of(new_base, new_perm);
        if (seen(w->visited, n_visited, key)) continue;
        w->visited[n_visited] = key;
        int fresh;
        if (j == 0) {
            for (int v = 0; v < NV - 1; v++)
                for (int t = 0; t < M; t++) w->y[v][t] = w->y[v + 1][t];
            fresh = NV - 1;
        } else if (j == NV - 1) {
            for (int v = NV - 1; v > 0; v--)
                for (int t = 0; t < M; t++) w->y[v][t] = w->y[v - 1][t];
            fresh = 0;
        } else {
            fresh = j;
        }
        for (int i = 0; i < D; i++) { w->base[i] = new_base[i]; w->perm[i] = new_perm[i]; }
        memcpy(w->verts, new_verts, sizeof new_verts);
        evaluate_vertex(cx, w->at, w->verts[fresh], w->y[fresh]);
        return 1;
    }
    return 0;
}

/* y ≈ gain u + offset through the simplex's vertex outputs */
static void affine_model(real y[NV][M], int verts[NV][D], const int perm[D], real gain[M][D],
                         real offset[M]) {
    const real n_div = (real)PREFIX_DIVISIONS;
    for (int j = 1; j <= D; j++) {
        int col = perm[j - 1];
        for (int t = 0; t < M; t++) gain[t][col] = n_div * (y[j][t] - y[j - 1][t]);
    }
    for (int t = 0; t < M; t++) {
        real s = y[0][t];
        for (int i = 0; i < D; i++) s -= gain[t][i] * (real)verts[0][i] / n_div;
        offset[t] = s;
    }
}

/* min xᵀ G x + 2 gᵀ x over [0, 1]^d by a primal active set from the given x and state
 * (0 free, 1 at 0, 2 at 1); a release that leaves G_FF singular undone and that bound held
 * (its multiplier was rounding); 1 when the KKT conditions hold */
static int box_active_set(real gram[D][D], const real g[D], real x[D], int state[D],
                          real mat[4][4], real rhs[4], real grad[D], real step[D]) {
    real scale = 0;
    for (int i = 0; i < D; i++) scale = maxr(maxr(scale, R_FABS(gram[i][i])), R_FABS(g[i]));
    real tol = (real)TOL_KKT * (scale + 1);
    int held[D] = {0}, released = -1;
    for (int it = 0; it < 4 * D; it++) {
        for (int i = 0; i < D; i++) {
            real s = g[i];
            for (int j = 0; j < D; j++) s += gram[i][j] * x[j];
            grad[i] = s;
        }
        int stationary = 1; /* the free coordinates' gradient within tol: the face's minimiser */
        for (int i = 0; i < D; i++)
            if (state[i] == 0 && R_FABS(grad[i]) > tol) stationary = 0;
        real size = 0;
        if (!stationary) {
            int k = 0;
            for (int i = 0; i < D; i++) {
                if (state[i] != 0) continue;
                int q = 0;
                for (int j = 0; j < D; j++)
                    if (state[j] == 0) mat[k][q++] = gram[i][j];
                rhs[k] = -grad[i];
                k++;
            }
            if (!gauss_solve(mat, rhs, k)) { /* a release left G_FF singular: rounding */
                if (released < 0) return 0;
                state[released] = x[released] == 0 ? 1 : 2;
                held[released] = 1;
                released = -1;
                continue;
            }
            released = -1;
            int r = 0;
            for (int i = 0; i < D; i++) {
                step[i] = 0;
                if (state[i] == 0) { step[i] = rhs[r]; size = maxr(size, R_FABS(rhs[r])); r++; }
            }
        }
        if (stationary || size <= (real)TOL_STEP) { /* the face's minimiser: the multipliers */
            int worst = -1;
            real most = -tol;
            for (int i = 0; i < D; i++) {
                if (state[i] == 0 || held[i]) continue;
                real v = state[i] == 1 ? grad[i] : -grad[i];
                if (v < most) { most = v; worst = i; }
            }
            if (worst < 0) return 1;
            state[worst] = 0;
            released = worst;
            continue;
        }
        real alpha = 1;
        int block = -1;
        for (int i = 0; i < D; i++) {
            if (step[i] < 0 && -x[i] > alpha * step[i]) { alpha = -x[i] / step[i]; block = i; }
            else if (step[i] > 0 && 1 - x[i] < alpha * step[i]) { alpha = (1 - x[i]) / step[i]; block = i; }
        }
        for (int i = 0; i < D; i++) x[i] += alpha * step[i];
        if (block >= 0) {
            x[block] = step[block] < 0 ? (real)0 : (real)1;
            state[block] = step[block] < 0 ? 1 : 2;
        }
    }
    return 0;
}

/* argmin ||gain u + offset − target|| over u ∈ [0, 1]^d, exactly: the active set from the
 * centre, all free; on a singular G from the corner the centre's gradient points to, none
 * free (the free columns then stay independent); else every assignment of the coordinates
 * to a bound or free */
static void box_least_squares(real gain[M][D], const real offset[M], const real target[M],
                              real u_out[D], real mat[4][4], real rhs[4]) {
    real flat[D * D], gram[D][D], g[D], residual[M], c0 = 0;
    for (int t = 0; t < M; t++) { residual[t] = offset[t] - target[t]; c0 += residual[t] * residual[t]; }
    gram_of_columns(gain, residual, flat, g);
    memcpy(gram, flat, sizeof gram);
    int state[D] = {0}, free_[D];
    real cand[D] = {(real)0.5, (real)0.5, (real)0.5, (real)0.5}, grad[D];
    int solved = box_active_set(gram, g, cand, state, mat, rhs, grad, u_out);
    if (!solved) { /* a singular G_FF: from the corner the centre's gradient points to */
        for (int i = 0; i < D; i++) {
            real s = g[i];
            for (int j = 0; j < D; j++) s += gram[i][j] * (real)0.5;
            cand[i] = s < 0 ? (real)1 : (real)0;
            state[i] = s < 0 ? 2 : 1;
        }
        solved = box_active_set(gram, g, cand, state, mat, rhs, grad, u_out);
    }
    if (solved) {
        for (int i = 0; i < D; i++) u_out[i] = cand[i];
        return;
    }
    real best = INFINITY;
    int total = 1;
    for (int i = 0; i < D; i++) total *= 3;
    for (int code = 0; code < total; code++) {
        int c = code, k = 0;
        for (int i = 0; i < D; i++) {
            state[i] = c % 3; /* 0 free, 1 at 0, 2 at 1 */
            c /= 3;
            if (state[i] == 0) free_[k++] = i;
            else cand[i] = state[i] == 1 ? (real)0 : (real)1;
        }
        if (k > 0) {
            for (int r = 0; r < k; r++) {
                int fr = free_[r];
                for (int q = 0; q < k; q++) mat[r][q] = gram[fr][free_[q]];
                real s = -g[fr];
                for (int i = 0; i < D; i++)
                    if (state[i] == 2) s -= gram[fr][i];
                rhs[r] = s;
            }
            if (!gauss_solve(mat, rhs, k)) continue;
            int inside = 1;
            for (int r = 0; r < k; r++) {
                if (rhs[r] < -(real)TOL_BOX || rhs[r] > 1 + (real)TOL_BOX) inside = 0;
                cand[free_[r]] = minr(maxr(rhs[r], 0), 1);
            }
            if (!inside) continue;
        }
        real value = c0;
        for (int i = 0; i < D; i++) {
            value += 2 * g[i] * cand[i];
            for (int j = 0; j < D; j++) value += cand[i] * gram[i][j] * cand[j];
        }
        if (value < best) {
            best = value;
            for (int i = 0; i < D; i++) u_out[i] = cand[i];
        }
    }
}

static void combine(const real lam[NV], int verts[NV][D], real u[D]) {
    for (int i = 0; i < D; i++) {
        real s = 0;
        for (int j = 0; j < NV; j++) s += lam[j] * (real)verts[j][i];
        u[i] = s / (real)PREFIX_DIVISIONS;
    }
}

/* walk from the simplex of u_start toward target, the map read at the measured outputs
 * located in at; the input into u_out */
static void search(const context *cx, located *at, const real u_start[D], const real target[M],
                   real u_out[D]) {
    static const real lo[D] = {0, 0, 0, 0};
    static const int npts[D] = {PREFIX_DIVISIONS + 1, PREFIX_DIVISIONS + 1, PREFIX_DIVISIONS + 1,
                                PREFIX_DIVISIONS + 1};
    const real step1 = (real)1 / (real)PREFIX_DIVISIONS;
    const real step[D] = {step1, step1, step1, step1};
    walk w;
    real frac[D];
    locate(D, u_start, lo, step, npts, w.base, frac, w.perm);
    simplex_vertices(w.base, w.perm, w.verts);
    w.at = at;
    for (int j = 0; j < NV; j++) evaluate_vertex(cx, at, w.verts[j], w.y[j]);
    int reads = NV;
    real lam[NV], plam[NV], work[NV], mat[4][4], rhs[4], best_u[D] = {0}, gain[M][D], offset[M];
    int members[NV], order[NV], new_base[D], new_perm[D];
    for (int j = 0; j < NV; j++) members[j] = j;
    int n_visited = 1;
    w.visited[0] = key_of(w.base, w.perm);
    long long jumped[PREFIX_MAX_JUMPS + 1];
    jumped[0] = w.visited[0];
    int n_jumps = 0, reachable = 0, capped = 0, allowed = PREFIX_WALK_STEPS;
    real best_dist = INFINITY;
    for (;;) {
        int steps = 0; /* the paper's walk: across the facet of the most negative weight */
        for (;;) {
            int ok = affine_weights(w.y, members, NV, target, lam, mat, rhs);
            if (ok) {
                real low = lam[0];
                for (int j = 1; j < NV; j++) low = minr(low, lam[j]);
                if (low >= -(real)TOL) {
                    reachable = 1;
                    combine(lam, w.verts, best_u);
                    best_dist = 0;
                    break;
                }
            }
            if (reads >= PREFIX_MAX_READS) { capped = 1; break; }
            if (steps >= allowed) break; /* still far: leave it to the quasi-gradient */
            int n_cand = 0;
            if (ok) {
                for (int j = 0; j < NV; j++)
                    if (lam[j] < -(real)TOL) order[n_cand++] = j;
                sort_by(order, n_cand, lam);
            }
            if (!move(cx, order, n_cand, &w, n_visited)) break; /* blocked by the box */
            n_visited++;
            reads++;
            steps++;
        }
        if (reachable) break;
        /* the quasi-gradient: the nearest point of this output simplex, then the minimiser of
         * the simplex's affine model over the whole box */
        real dist = project_on_simplex(w.y, target, plam, work, members, mat, rhs);
        for (int j = 0; j < NV; j++) members[j] = j;
        if (dist < best_dist) { best_dist = dist; combine(plam, w.verts, best_u); }
        if (capped) break;
        affine_model(w.y, w.verts, w.perm, gain, offset);
        box_least_squares(gain, offset, target, w.u, mat, rhs);
        allowed = PREFIX_WALK_STEPS;
        for (int i = 0; i < D; i++)
            if (w.u[i] <= (real)TOL_BOX || w.u[i] >= 1 - (real)TOL_BOX) allowed = 0;
        locate(D, w.u, lo, step, npts, new_base, frac, new_perm);
        int same = 1;
        for (int i = 0; i < D; i++)
            if (new_base[i] != w.base[i] || new_perm[i] != w.perm[i]) same = 0;
        if (same) break; /* the minimiser is in this simplex: its projection is the answer */
        long long key = key_of(new_base, new_perm);
        if (seen(jumped, n_jumps + 1, key)) break; /* the local models send it back and forth */
        if (n_jumps >= PREFIX_MAX_JUMPS || reads + NV > PREFIX_MAX_READS) { capped = 1; break; }
        jumped[++n_jumps] = key;
        for (int i = 0; i < D; i++) { w.base[i] = new_base[i]; w.perm[i] = new_perm[i]; }
        simplex_vertices(w.base, w.perm, w.verts);
        for (int j = 0; j < NV; j++) evaluate_vertex(cx, at, w.verts[j], w.y[j]);
        reads += NV;
        if (!seen(w.visited, n_visited, key)) w.visited[n_visited++] = key;
    }
    for (int i = 0; i < D; i++) u_out[i] = minr(maxr(best_u[i], 0), 1);
}

/* ---- the internal references of eq. (7) (internal_reference.py: reference_targets) ------- */
static void reference_targets(const real *obs, const context *cx, real z, real target[4]) {
    real e[3];
    for (int j = 0; j < 3; j++) e[j] = get(obs, PREFIX_F_ROT_ERR + j, PREFIX_S_ROT_ERR);
    real ang = R_SQRT(e[0] * e[0] + e[1] * e[1] + e[2] * e[2]);
    real k = ang < (real)1e-9 ? (real)0.5 : R_SIN((real)0.5 * ang) / ang;
    real dw = R_COS((real)0.5 * ang), dx = k * e[0], dy = k * e[1], dz = k * e[2];
    real rot[3][3];
    rot[0][0] = 1 - 2 * (dy * dy + dz * dz);
    rot[0][1] = 2 * (dx * dy - dw * dz);
    rot[0][2] = 2 * (dx * dz + dw * dy);
    rot[1][0] = 2 * (dx * dy + dw * dz);
    rot[1][1] = 1 - 2 * (dx * dx + dz * dz);
    rot[1][2] = 2 * (dy * dz - dw * dx);
    rot[2][0] = 2 * (dx * dz - dw * dy);
    rot[2][1] = 2 * (dy * dz + dw * dx);
    rot[2][2] = 1 - 2 * (dx * dx + dy * dy);
    real gain = (1 - PREFIX_DECAY_ATTITUDE) / PREFIX_TS;
    for (int j = 0; j < 3; j++) {
        real rate_r = 0, accel_r = 0;
        for (int i = 0; i < 3; i++) {
            rate_r += rot[i][j] * get(obs, PREFIX_F_OMEGA_REF + i, PREFIX_S_OMEGA_REF);
            accel_r += rot[i][j] * get(obs, PREFIX_F_DOMEGA_REF + i, PREFIX_S_DOMEGA_REF);
        }
        real rate_c = rate_r - gain * e[j];
        real next = PREFIX_DECAY_RATE * (cx->xs[X_RATE + j] - rate_c) + rate_c;
        target[j] = cx->weight[j] * (next + PREFIX_TS * accel_r);
    }
    real vz_r = get(obs, PREFIX_F_VZ_REF, PREFIX_S_VZ_REF), vz = cx->xs[X_VZ];
    real z_r = get(obs, PREFIX_F_Z_REF, PREFIX_S_Z_REF);
    real v_c = vz_r + PREFIX_K_Z * (z_r - z) + PREFIX_K_V * (vz_r - vz);
    real accel_z = get(obs, PREFIX_F_AZ_REF, PREFIX_S_AZ_REF);
    target[3] = cx->weight[3] * (PREFIX_DECAY_VERTICAL * (vz - v_c) + v_c + PREFIX_TS * accel_z);
}

/* ---- the loop's delay: the state the command will meet, through the map (delay.py) ------- */
static real predict_through_map(context *cx, real *obs, real z, const real in_flight[][4],
                                int delay, real b_true, real first[4]) {
    const real b_model = PREFIX_B_MODEL, ts = PREFIX_TS;
    real *xs = cx->xs;
    real u[4], out[4];
    for (int s = 0; s < delay; s++) {
        const real *c = in_flight[delay - s];
        for (int j = 0; j < 4; j++) {
            real r = xs[X_ROTOR + j];
            real equivalent = minr(1, maxr(0, r + (b_true / b_model) * (c[j] - r)));
            u[j] = equivalent * equivalent;
        }
        map_outputs(cx, u, out);
        for (int j = 0; j < 3; j++) {
            real rate_now = xs[X_RATE + j], rate_next = out[j] / cx->weight[j];
            real rate_ref = get(obs, PREFIX_F_OMEGA_REF + j, PREFIX_S_OMEGA_REF);
            real accel_ref = get(obs, PREFIX_F_DOMEGA_REF + j, PREFIX_S_DOMEGA_REF);
            real err = get(obs, PREFIX_F_ROT_ERR + j, PREFIX_S_ROT_ERR);
            err += ts * ((real)0.5 * (rate_now + rate_next) - rate_ref - (real)0.5 * ts * accel_ref);
            put(obs, PREFIX_F_ROT_ERR + j, PREFIX_S_ROT_ERR, err);
            put(obs, PREFIX_F_OMEGA_REF + j, PREFIX_S_OMEGA_REF, rate_ref + ts * accel_ref);
            put(obs, PREFIX_F_OMEGA + j, PREFIX_S_OMEGA, rate_next);
            xs[X_RATE + j] = rate_next;
        }
        real vz_next = out[3] / cx->weight[3];
        z += (real)0.5 * ts * (xs[X_VZ] + vz_next);
        xs[X_VZ] = vz_next;
        put(obs, PREFIX_F_VEL + 2, PREFIX_S_VEL, vz_next);
        put(obs, PREFIX_F_POS + 2, PREFIX_S_POS, z);
        real vz_ref = get(obs, PREFIX_F_VZ_REF, PREFIX_S_VZ_REF);
        real az_ref = get(obs, PREFIX_F_AZ_REF, PREFIX_S_AZ_REF);
        real z_ref = get(obs, PREFIX_F_Z_REF, PREFIX_S_Z_REF);
        put(obs, PREFIX_F_Z_REF, PREFIX_S_Z_REF, z_ref + ts * vz_ref + (real)0.5 * ts * ts * az_ref);
        put(obs, PREFIX_F_VZ_REF, PREFIX_S_VZ_REF, vz_ref + ts * az_ref);
        for (int j = 0; j < 4; j++) { /* the rotors, at the estimated response */
            real r = xs[X_ROTOR + j] + b_true * (c[j] - xs[X_ROTOR + j]);
            xs[X_ROTOR + j] = r;
            put(obs, PREFIX_F_ROTOR + j, PREFIX_S_ROTOR, r);
        }
        if (s == 0) {
            for (int j = 0; j < 3; j++) first[j] = xs[X_RATE + j];
            first[3] = vz_next;
        }
    }
    return z;
}

/* ---- one step of Figure 3 (controller.py: decide_batch) --------------------------------- */
void PREFIX_reset(PREFIX_state *st) {
    memset(st, 0, sizeof *st);
    st->response = PREFIX_B_MODEL;
    for (int j = 0; j < 4; j++) st->u[j] = PREFIX_U_HOVER;
    for (int d = 0; d <= MAXD; d++)
        for (int j = 0; j < 4; j++) st->sent[d][j] = PREFIX_HOVER_RATIO;
}

void PREFIX_decide(const PREFIX_real observation[N_OBS], PREFIX_state *st, PREFIX_real action[4]) {
    static const real weights[3] = {PREFIX_WEIGHT_X, PREFIX_WEIGHT_Y, PREFIX_WEIGHT_Z};
    const real b_model = PREFIX_B_MODEL;
    context cx;
    real obs[N_OBS], measured[4], target[4], u[4], pred[4], first[4] = {0};
    memcpy(obs, observation, sizeof obs);
    for (int j = 0; j < 3; j++) cx.weight[j] = weights[j];
    /* a planned manoeuvre (thrust feed-forward given) makes its vertical target reachable */
    cx.weight[3] = get(obs, PREFIX_F_THRUST_REF, PREFIX_S_THRUST_REF) > 0
                       ? PREFIX_PLANNED_VERTICAL_WEIGHT : PREFIX_VERTICAL_WEIGHT;
    real qx = get(obs, PREFIX_F_Q + 1, PREFIX_S_Q), qy = get(obs, PREFIX_F_Q + 2, PREFIX_S_Q);
    for (int j = 0; j < 3; j++) cx.xs[X_RATE + j] = get(obs, PREFIX_F_OMEGA + j, PREFIX_S_OMEGA);
    cx.xs[X_VZ] = get(obs, PREFIX_F_VEL + 2, PREFIX_S_VEL);
    cx.xs[X_TILT] = 1 - 2 * (qx * qx + qy * qy);
    for (int j = 0; j < 4; j++) cx.xs[X_ROTOR + j] = get(obs, PREFIX_F_ROTOR + j, PREFIX_S_ROTOR);
    real z = get(obs, PREFIX_F_POS + 2, PREFIX_S_POS);
    for (int j = 0; j < 4; j++) measured[j] = cx.xs[X_ROTOR + j];
    real b_true = b_model;
    if (PREFIX_OBSERVER && st->has_prev) {
        observer_update(st, measured);
        b_true = st->response;
    }
    for (int d = MAXD; d > 0; d--) memcpy(st->sent[d], st->sent[d - 1], sizeof st->sent[d]);
    int delay = PREFIX_OBSERVER && PREFIX_COMPENSATE_DELAY ? st->delay : 0;
    for (int j = 0; j < 4; j++) cx.eps[j] = st->eps[j];
    if (st->has_prev) /* eq. (10) on the measured [Ω, v_z] */
        for (int j = 0; j < 4; j++) cx.eps[j] += PREFIX_ALPHA * (st->pred[j] - cx.xs[j] - cx.eps[j]);
    if (delay > 0) z = predict_through_map(&cx, obs, z, (const real(*)[4])st->sent, delay, b_true, first);
    reference_targets(obs, &cx, z, target);
    located at; /* the measured outputs' cells, for the search and the prediction after it */
    locate_outputs(&cx, &at);
    search(&cx, &at, st->u, target, u);
    real ueff[4]; /* Prediction M at the chosen input, kept for the adaptation */
    for (int j = 0; j < 4; j++) ueff[j] = effective_input(&at, j, u[j]);
    outputs_from(&cx, &at, ueff, pred);
    for (int j = 0; j < 4; j++) {
        st->pred[j] = delay > 0 ? first[j] + cx.eps[j] : pred[j] / cx.weight[j] + cx.eps[j];
        st->u[j] = u[j];
        real c = R_SQRT(maxr(u[j], 0));
        if (PREFIX_OBSERVER) /* at the rotor speed the command meets */
            c = clampr(cx.xs[X_ROTOR + j] + (b_model / b_true) * (c - cx.xs[X_ROTOR + j]), 0, 1);
        st->rotor_prev[j] = measured[j];
        st->sent[0][j] = c;
        action[j] = 2 * c - 1;
    }
    for (int j = 0; j < 4; j++) st->eps[j] = cx.eps[j];
    st->has_prev = 1;
}
