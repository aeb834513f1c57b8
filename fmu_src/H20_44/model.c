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
        double x = s->d.r[R_axle_x(j)];
        AxleSpec a = truck_axle(s, j, 3 + 2 * (j - 1), 0, x, x - x1);
        veh_add_axle(v, &a);
    }
    return 1;
}

void truck_body_outputs(Slave *s, const Vehicle *v, const double dq[], const double qd[]) {
    (void)v;
    truck_write_body(s, R_body_z, dq[0], dq[1], dq[2], qd[0], qd[1], qd[2]);
}
