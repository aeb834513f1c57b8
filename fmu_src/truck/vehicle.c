/* The truck engine: assembly, static equilibrium, forces and RK4 (docs/model.md). */
#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <string.h>

#include "vehicle.h"

double veh_row_dot(const double row[], const double x[], int n) {
    double s = 0;
    for (int k = 0; k < n; k++) s += row[k] * x[k];
    return s;
}

void veh_init(Vehicle *v, int n_coords, double gravity) {
    memset(v, 0, sizeof *v);
    v->n = n_coords;
    v->gravity = gravity;
    v->kingpin_body = -1;
}

int veh_add_body(Vehicle *v, double mass, double pitch_inertia, double roll_inertia,
                 const double z_row[], const double pitch_row[], const double roll_row[]) {
    int b = v->n_bodies++;
    v->body_mass[b] = mass;
    v->body_inertia[b][0] = pitch_inertia;
    v->body_inertia[b][1] = roll_inertia;
    memcpy(v->body_row[b][0], z_row, sizeof(double) * v->n);
    memcpy(v->body_row[b][1], pitch_row, sizeof(double) * v->n);
    memcpy(v->body_row[b][2], roll_row, sizeof(double) * v->n);
    return b;
}

void veh_add_axle(Vehicle *v, const AxleSpec *a) {
    int j = v->n_axles++;
    v->axle_coord[j] = a->coord;
    v->axle_body[j] = a->body;
    for (int side = 0; side < 2; side++) {
        int w = 2 * j + side;
        double sgn = side == 0 ? 1.0 : -1.0; /* left is +y */
        double ys = sgn * a->spring_track, yt = sgn * a->tire_track;
        for (int k = 0; k < v->n; k++) {
            /* body point above the spring: z + x theta + y phi */
            double body_w = v->body_row[a->body][0][k] + a->x * v->body_row[a->body][1][k] +
                            ys * v->body_row[a->body][2][k];
            v->G[w][k] = -body_w;
            v->H[w][k] = 0;
        }
        v->G[w][a->coord] += 1.0;
        v->G[w][a->coord + 1] += ys;
        v->H[w][a->coord] = 1.0;
        v->H[w][a->coord + 1] = yt;
        v->ks[w] = a->spring;
        v->cs[w] = a->damper;
        v->ff[w] = a->friction;
        v->kf[w] = a->friction_stiffness;
        v->kt[w] = a->tire;
        v->ct[w] = a->tire_damper;
        v->offset[w] = a->offset;
    }
    v->n_wheels = 2 * v->n_axles;
    /* the axle's own mass and roll inertia, on its own coordinates */
    v->M[a->coord * v->n + a->coord] += a->mass;
    v->M[(a->coord + 1) * v->n + a->coord + 1] += a->roll_inertia;
    v->Qg[a->coord] -= a->mass * v->gravity;
}

/* Solve A x = b (n x n, row major) by Gaussian elimination with partial pivoting.
 * A and b are overwritten. Returns 0 if A is singular. */
static int solve(int n, double *A, double *b, double *x) {
    for (int c = 0; c < n; c++) {
        int p = c;
        for (int r = c + 1; r < n; r++)
            if (fabs(A[r * n + c]) > fabs(A[p * n + c])) p = r;
        if (!(fabs(A[p * n + c]) > 1e-300)) return 0;
        if (p != c) {
            for (int k = 0; k < n; k++) {
                double t = A[c * n + k]; A[c * n + k] = A[p * n + k]; A[p * n + k] = t;
            }
            double t = b[c]; b[c] = b[p]; b[p] = t;
        }
        for (int r = c + 1; r < n; r++) {
            double f = A[r * n + c] / A[c * n + c];
            if (f == 0) continue;
            for (int k = c; k < n; k++) A[r * n + k] -= f * A[c * n + k];
            b[r] -= f * b[c];
        }
    }
    for (int r = n - 1; r >= 0; r--) {
        double s = b[r];
        for (int k = r + 1; k < n; k++) s -= A[r * n + k] * x[k];
        x[r] = s / A[r * n + r];
    }
    return 1;
}

int veh_state_size(const Vehicle *v) { return 2 * v->n + v->n_wheels; }

int veh_equilibrium(const Vehicle *v, const double z_road[], double y[], char *err, int errlen) {
    int n = v->n;
    double K[VEH_MAX_COORD * VEH_MAX_COORD] = {0}, rhs[VEH_MAX_COORD], q[VEH_MAX_COORD];
    memcpy(rhs, v->Qg, sizeof(double) * n);
    for (int w = 0; w < v->n_wheels; w++) {
        for (int r = 0; r < n; r++) {
            for (int c = 0; c < n; c++)
                K[r * n + c] += v->ks[w] * v->G[w][r] * v->G[w][c] + v->kt[w] * v->H[w][r] * v->H[w][c];
            rhs[r] += v->kt[w] * v->H[w][r] * z_road[w];
        }
    }
    if (!solve(n, K, rhs, q)) {
        snprintf(err, errlen, "the stiffness matrix is singular: no static equilibrium");
        return 0;
    }
    for (int k = 0; k < n; k++) {
        if (!isfinite(q[k])) {
            snprintf(err, errlen, "the static equilibrium overflows (coordinate %d = %g): a "
                     "parameter or road height is out of range", k + 1, q[k]);
            return 0;
        }
    }
    memset(y, 0, sizeof(double) * veh_state_size(v));
    memcpy(y, q, sizeof(double) * n);
    for (int w = 0; w < v->n_wheels; w++) {
        double ct = z_road[w] - veh_row_dot(v->H[w], q, n);
        if (!(ct > 0)) {
            snprintf(err, errlen, "wheel[%d] would lift at rest on the road heights given "
                     "(tire compression %g m): no static equilibrium with every wheel on the road",
                     w + 1, ct);
            return 0;
        }
    }
    return 1;
}

int veh_finalize(Vehicle *v, char *err, int errlen) {
    int n = v->n;
    /* bodies into the mass matrix and gravity */
    for (int b = 0; b < v->n_bodies; b++) {
        const double m[3] = {v->body_mass[b], v->body_inertia[b][0], v->body_inertia[b][1]};
        for (int d = 0; d < 3; d++)
            for (int r = 0; r < n; r++)
                for (int c = 0; c < n; c++)
                    v->M[r * n + c] += m[d] * v->body_row[b][d][r] * v->body_row[b][d][c];
        for (int r = 0; r < n; r++) v->Qg[r] -= v->body_mass[b] * v->gravity * v->body_row[b][0][r];
    }
    for (int c = 0; c < n; c++) {
        double A[VEH_MAX_COORD * VEH_MAX_COORD], e[VEH_MAX_COORD] = {0}, x[VEH_MAX_COORD];
        memcpy(A, v->M, sizeof(double) * n * n);
        e[c] = 1;
        if (!solve(n, A, e, x)) {
            snprintf(err, errlen, "the mass matrix is singular");
            return 0;
        }
        for (int r = 0; r < n; r++) v->Minv[r * n + c] = x[r];
    }
    /* static state and forces on a flat road */
    double zero[VEH_MAX_WHEELS] = {0}, y[VEH_MAX_STATE];
    if (!veh_equilibrium(v, zero, y, err, errlen)) return 0;
    memcpy(v->q_static, y, sizeof(double) * n);
    VehicleForces f;
    veh_forces(v, y, zero, zero, &f);
    for (int w = 0; w < v->n_wheels; w++) {
        v->c_static[w] = f.comp[w];
        v->tire_static[w] = f.tire[w];
        v->susp_static[w] = f.susp[w];
    }
    v->kingpin_static = f.kingpin;
    return 1;
}

void veh_forces(const Vehicle *v, const double y[], const double z_road[], const double dz_road[],
                VehicleForces *out) {
    int n = v->n;
    const double *q = y, *qd = y + n, *fr = y + 2 * n;
    double Q[VEH_MAX_COORD];
    memcpy(Q, v->Qg, sizeof(double) * n);
    for (int w = 0; w < v->n_wheels; w++) {
        double c = veh_row_dot(v->G[w], q, n), cd = veh_row_dot(v->G[w], qd, n);
        double fs = v->ks[w] * c + v->cs[w] * cd + fr[w];
        double ct = z_road[w] - veh_row_dot(v->H[w], q, n);
        double ctd = dz_road[w] - veh_row_dot(v->H[w], qd, n);
        double ft = 0;
        if (ct > 0) {
            ft = v->kt[w] * ct + v->ct[w] * ctd;
            if (ft < 0) ft = 0; /* a tire never pulls */
        }
        out->comp[w] = c;
        out->susp[w] = fs;
        out->fric[w] = fr[w];
        out->tire[w] = ft;
        out->contact[w] = ct > 0;
        for (int k = 0; k < n; k++) Q[k] += -fs * v->G[w][k] + ft * v->H[w][k];
    }
    for (int r = 0; r < n; r++) out->qdd[r] = veh_row_dot(v->Minv + r * n, Q, n);
    out->kingpin = 0;
    if (v->kingpin_body >= 0) {
        /* trailer vertical equation: m (z'' + g) = F_kp + its suspension forces */
        int b = v->kingpin_body;
        double f = v->body_mass[b] * (veh_row_dot(v->body_row[b][0], out->qdd, n) + v->gravity);
        for (int j = 0; j < v->n_axles; j++)
            if (v->axle_body[j] == b) f -= out->susp[2 * j] + out->susp[2 * j + 1];
        out->kingpin = f;
    }
}

/* dy/dt. The friction element (Jenkins): f' = kf c' unless sliding (|f| >= ff, f c' > 0). */
static void rhs(const Vehicle *v, const double y[], const double z[], const double dz[], double dy[]) {
    int n = v->n;
    VehicleForces f;
    veh_forces(v, y, z, dz, &f);
    memcpy(dy, y + n, sizeof(double) * n);
    memcpy(dy + n, f.qdd, sizeof(double) * n);
    for (int w = 0; w < v->n_wheels; w++) {
        double cd = veh_row_dot(v->G[w], y + n, n), fr = y[2 * n + w];
        int sliding = fabs(fr) >= v->ff[w] && fr * cd > 0;
        dy[2 * n + w] = (v->ff[w] > 0 && !sliding) ? v->kf[w] * cd : 0.0;
    }
}

int veh_check_range(const Vehicle *v, const double y[], const double z_road[], char *err,
                    int errlen) {
    int n = v->n;
    const double *q = y, *qd = y + n;
    static const char *what[3] = {"vertical", "pitch", "roll"};
    for (int k = 0; k < veh_state_size(v); k++) {
        if (!isfinite(y[k])) {
            snprintf(err, errlen, "state component %d = %g is not a finite number", k + 1, y[k]);
            return 0;
        }
    }
    for (int w = 0; w < v->n_wheels; w++) {
        double c = veh_row_dot(v->G[w], q, n) - v->c_static[w];
        double ct = z_road[w] - veh_row_dot(v->H[w], q, n);
        if (fabs(c) > VEH_MAX_DEFLECTION || ct > VEH_MAX_DEFLECTION || -ct > VEH_MAX_LIFT) {
            snprintf(err, errlen, "wheel[%d]: suspension deflection %g m, tire compression %g m "
                     "(physically possible: |deflection| and compression <= %g m, lift <= %g m)",
                     w + 1, c, ct, VEH_MAX_DEFLECTION, VEH_MAX_LIFT);
            return 0;
        }
        if (!(fabs(y[2 * n + w]) <= v->ff[w])) {
            snprintf(err, errlen, "wheel[%d]: friction force %g N beyond its slip force %g N",
                     w + 1, y[2 * n + w], v->ff[w]);
            return 0;
        }
    }
    for (int b = 0; b < v->n_bodies; b++) {
        for (int d = 0; d < 3; d++) {
            double rate = veh_row_dot(v->body_row[b][d], qd, n);
            if (fabs(rate) > VEH_MAX_VELOCITY) {
                snprintf(err, errlen, "body %d: %s rate %g (physically possible: at most %g m/s "
                         "or rad/s)", b + 1, what[d], rate, VEH_MAX_VELOCITY);
                return 0;
            }
        }
    }
    for (int j = 0; j < v->n_axles; j++) {
        int c = v->axle_coord[j];
        if (fabs(qd[c]) > VEH_MAX_VELOCITY || fabs(qd[c + 1]) > VEH_MAX_VELOCITY) {
            snprintf(err, errlen, "axle[%d]: vertical velocity %g m/s, roll rate %g rad/s "
                     "(physically possible: at most %g)", j + 1, qd[c], qd[c + 1], VEH_MAX_VELOCITY);
            return 0;
        }
    }
    return 1;
}

/* C = A B, all N x N row major */
static void mat_mul(int N, const double *A, const double *B, double *C) {
    for (int r = 0; r < N; r++) {
        for (int c = 0; c < N; c++) C[r * N + c] = 0.0;
        for (int k = 0; k < N; k++) {
            double a = A[r * N + k];
            if (a == 0.0) continue;
            for (int c = 0; c < N; c++) C[r * N + c] += a * B[k * N + c];
        }
    }
}

#define VEH_N2 (2 * VEH_MAX_COORD)

static double inf_norm(int N, const double *A) {
    double norm = 0;
    for (int r = 0; r < N; r++) {
        double row = 0;
        for (int c = 0; c < N; c++) row += fabs(A[r * N + c]);
        if (row > norm) norm = row;
    }
    return norm;
}

/* Spectral radius of RK4's amplification matrix R(hA) = I + hA + (hA)^2/2 + (hA)^3/6 + (hA)^4/24
 * for the linearised model with every tire on the road, the friction elements sticking (their
 * stiffness in parallel with the springs) or sliding. rho(R) = lim ||R^N||^(1/N), from 40
 * squarings of R, normalised at each (N = 2^40: the error is ~ log(cond)/N). */
static double rk4_radius(const Vehicle *v, int stick, double h) {
    int n = v->n, N = 2 * n;
    double K[VEH_MAX_COORD * VEH_MAX_COORD] = {0}, C[VEH_MAX_COORD * VEH_MAX_COORD] = {0};
    double A[VEH_N2 * VEH_N2] = {0}, T[VEH_N2 * VEH_N2], U[VEH_N2 * VEH_N2];
    for (int w = 0; w < v->n_wheels; w++) {
        double k = v->ks[w] + (stick && v->ff[w] > 0 ? v->kf[w] : 0.0);
        for (int r = 0; r < n; r++)
            for (int c = 0; c < n; c++) {
                K[r * n + c] += k * v->G[w][r] * v->G[w][c] + v->kt[w] * v->H[w][r] * v->H[w][c];
                C[r * n + c] += v->cs[w] * v->G[w][r] * v->G[w][c] + v->ct[w] * v->H[w][r] * v->H[w][c];
            }
    }
    for (int r = 0; r < n; r++) {
        A[r * N + n + r] = h;
        for (int c = 0; c < n; c++) {
            double mk = 0, mc = 0;
            for (int k = 0; k < n; k++) {
                mk += v->Minv[r * n + k] * K[k * n + c];
                mc += v->Minv[r * n + k] * C[k * n + c];
            }
            A[(n + r) * N + c] = -h * mk;
            A[(n + r) * N + n + c] = -h * mc;
        }
    }
    /* Horner: R = I + hA (I + hA/2 (I + hA/3 (I + hA/4))) */
    for (int k = 0; k < N * N; k++) T[k] = A[k] / 4.0;
    for (int d = 3; d >= 1; d--) {
        for (int k = 0; k < N; k++) T[k * N + k] += 1.0;
        mat_mul(N, A, T, U);
        for (int k = 0; k < N * N; k++) T[k] = U[k] / d;
    }
    for (int k = 0; k < N; k++) T[k * N + k] += 1.0;
    double log_scale = 0, norm;
    for (int j = 0;; j++) {
        norm = inf_norm(N, T);
        if (norm == 0.0 || !isfinite(norm)) return norm;
        if (j == 40) break;
        for (int k = 0; k < N * N; k++) T[k] /= norm;
        log_scale = 2.0 * (log_scale + log(norm));
        mat_mul(N, T, T, U);
        memcpy(T, U, sizeof(double) * N * N);
    }
    return exp((log_scale + log(norm)) / 1099511627776.0); /* 2^40 */
}

#define RK4_GROWTH_TOL 1e-9 /* rho(R) <= 1 + this: not growing */

/* Stable for both friction states? If not, *stick says which one grows and *rho how fast. */
static int rk4_stable_at(const Vehicle *v, double h, int *stick, double *rho) {
    for (int st = 1; st >= 0; st--) {
        double r = rk4_radius(v, st, h);
        if (!(r <= 1.0 + RK4_GROWTH_TOL)) {
            *stick = st;
            *rho = r;
            return 0;
        }
    }
    return 1;
}

int veh_rk4_stable(const Vehicle *v, double h, char *err, int errlen) {
    int stick = 0, which;
    double rho = 0, r;
    if (rk4_stable_at(v, h, &stick, &rho)) return 1;
    /* the largest stable step: halve until stable, then bisect */
    double lo = h, hi = h;
    int k;
    for (k = 0; k < 1100 && !rk4_stable_at(v, lo, &which, &r); k++) hi = lo, lo *= 0.5;
    if (k == 1100) {
        snprintf(err, errlen, "a step of %g s is outside RK4's stability region for these "
                 "parameters, and so is every step down to %g s", h, lo);
        return 0;
    }
    for (k = 0; k < 40; k++) {
        double mid = 0.5 * (lo + hi);
        if (rk4_stable_at(v, mid, &which, &r)) lo = mid;
        else hi = mid;
    }
    snprintf(err, errlen, "a step of %g s is outside RK4's stability region for these parameters: "
             "the stiffest mode (every tire on the road, the interleaf friction %s) grows by a "
             "factor %.6g per step; RK4 is stable for steps up to %.4g s", h,
             stick ? "sticking" : "sliding", rho, lo);
    return 0;
}

int veh_same(const Vehicle *a, const Vehicle *ref, char *err, int errlen) {
    if (a->n != ref->n || a->n_bodies != ref->n_bodies || a->n_axles != ref->n_axles ||
        a->n_wheels != ref->n_wheels) {
        snprintf(err, errlen, "%d coordinates, %d bodies, %d axles, %d wheels; the model has %d, "
                 "%d, %d, %d", a->n, a->n_bodies, a->n_axles, a->n_wheels, ref->n, ref->n_bodies,
                 ref->n_axles, ref->n_wheels);
        return 0;
    }
    if (a->kingpin_body != ref->kingpin_body) {
        snprintf(err, errlen, "kingpin body %d; the model has %d", a->kingpin_body, ref->kingpin_body);
        return 0;
    }
    for (int j = 0; j < VEH_MAX_AXLES; j++) {
        if (a->axle_coord[j] != ref->axle_coord[j] || a->axle_body[j] != ref->axle_body[j]) {
            snprintf(err, errlen, "axle %d on coordinate %d of body %d; the model has %d of %d",
                     j + 1, a->axle_coord[j], a->axle_body[j], ref->axle_coord[j], ref->axle_body[j]);
            return 0;
        }
    }
    /* the doubles, bit for bit (the same build computes them the same way), skipping the
     * padding between the integers and G */
    size_t m0 = offsetof(Vehicle, M), m1 = offsetof(Vehicle, kingpin_body);
    size_t g0 = offsetof(Vehicle, G), g1 = sizeof(Vehicle);
    if (memcmp((const char *)a + m0, (const char *)ref + m0, m1 - m0) != 0 ||
        memcmp((const char *)a + g0, (const char *)ref + g0, g1 - g0) != 0) {
        snprintf(err, errlen, "its matrices or static values differ from those of the model "
                 "built from its parameters");
        return 0;
    }
    return 1;
}

int veh_integrate(const Vehicle *v, double y[], const double z0[], const double dz[], double h,
                  int n_sub, char *err, int errlen) {
    int m = veh_state_size(v), nw = v->n_wheels;
    double dt = h / n_sub;
    double k1[VEH_MAX_STATE], k2[VEH_MAX_STATE], k3[VEH_MAX_STATE], k4[VEH_MAX_STATE];
    double yt[VEH_MAX_STATE], z[VEH_MAX_WHEELS];
    for (int s = 0; s < n_sub; s++) {
        double t0 = s * dt;
        for (int w = 0; w < nw; w++) z[w] = z0[w] + dz[w] * t0;
        rhs(v, y, z, dz, k1);
        for (int w = 0; w < nw; w++) z[w] = z0[w] + dz[w] * (t0 + 0.5 * dt);
        for (int k = 0; k < m; k++) yt[k] = y[k] + 0.5 * dt * k1[k];
        rhs(v, yt, z, dz, k2);
        for (int k = 0; k < m; k++) yt[k] = y[k] + 0.5 * dt * k2[k];
        rhs(v, yt, z, dz, k3);
        for (int w = 0; w < nw; w++) z[w] = z0[w] + dz[w] * (t0 + dt);
        for (int k = 0; k < m; k++) yt[k] = y[k] + dt * k3[k];
        rhs(v, yt, z, dz, k4);
        for (int k = 0; k < m; k++) y[k] += dt / 6.0 * (k1[k] + 2 * k2[k] + 2 * k3[k] + k4[k]);
        /* return map: the friction force never exceeds the slip force */
        for (int w = 0; w < nw; w++) {
            double *fr = &y[2 * v->n + w];
            if (*fr > v->ff[w]) *fr = v->ff[w];
            if (*fr < -v->ff[w]) *fr = -v->ff[w];
        }
        if (!veh_check_range(v, y, z, err, errlen)) return s + 1;
    }
    return 0;
}
