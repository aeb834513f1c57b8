/* The truck engine: assembly, static equilibrium, forces and RK4 (docs/model.md). */
#include <math.h>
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

void veh_integrate(const Vehicle *v, double y[], const double z0[], const double dz[], double h,
                   int n_sub) {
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
    }
}
