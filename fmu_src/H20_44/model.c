/* H20-44 geometry: q = [z, theta, phi, za1, phia1, za2, phia2] (docs/model.md). */
#include <string.h>

#include "truck.h"

#define P(name) (s->d.r[R_##name])

int truck_build(const Slave *s, Vehicle *v, char *err, int errlen) {
    (void)err;
    (void)errlen;
    veh_init(v, 7, P(gravity));
    double z[7] = {1, 0, 0, 0, 0, 0, 0}, th[7] = {0, 1, 0, 0, 0, 0, 0}, ph[7] = {0, 0, 1, 0, 0, 0, 0};
    veh_add_body(v, P(body_mass), P(body_pitchInertia), P(body_rollInertia), z, th, ph);
    double x1 = s->d.r[R_axle_x(1)];
    for (int j = 1; j <= 2; j++) {
        double k = s->d.r[R_axle_springStiffness(j)], m = s->d.r[R_axle_mass(j)];
        AxleSpec a = {
            .coord = 3 + 2 * (j - 1), .body = 0, .x = s->d.r[R_axle_x(j)],
            .mass = m, .roll_inertia = s->d.r[R_axle_rollInertia(j)],
            .spring = k, .damper = truck_damper(P(dampingRatio), k, m),
            .friction = s->d.r[R_axle_frictionForce(j)],
            .friction_stiffness = s->d.r[R_axle_frictionStiffness(j)],
            .tire = s->d.r[R_axle_tireStiffness(j)], .tire_damper = s->d.r[R_axle_tireDamping(j)],
            .spring_track = s->d.r[R_axle_springTrack(j)], .tire_track = s->d.r[R_axle_tireTrack(j)],
            .offset = s->d.r[R_axle_x(j)] - x1,
        };
        veh_add_axle(v, &a);
    }
    return 1;
}

void truck_body_outputs(Slave *s, const Vehicle *v, const double dq[], const double qd[]) {
    (void)v;
    double *r = s->d.r;
    r[R_body_z] = dq[0];
    r[R_body_pitch] = dq[1];
    r[R_body_roll] = dq[2];
    r[R_body_vz] = qd[0];
    r[R_body_pitchRate] = qd[1];
    r[R_body_rollRate] = qd[2];
}
