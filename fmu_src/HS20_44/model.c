/* HS20-44 geometry: q = [z1, theta1, phi1, theta2, phi2, za1, phia1, za2, phia2, za3, phia3].
 * The trailer's vertical coordinate is eliminated by the kingpin constraint: its kingpin
 * point moves with the tractor's fifth wheel, z2 = z1 + xf theta1 - d6 theta2 (docs/model.md). */
#include <stdio.h>
#include <string.h>

#include "truck.h"

#define P(name) (s->d.r[R_##name])
#define NQ 11

int truck_build(const Slave *s, Vehicle *v, char *err, int errlen) {
    double xf = P(fifthWheel_x), x2 = s->d.r[R_axle_x(2)];
    double kingpin_to_axle = P(trailerAxleDistance) + (xf - x2);
    if (!(kingpin_to_axle > 0)) {
        snprintf(err, errlen, "trailerAxleDistance = %g m puts the trailer axle ahead of the "
                 "kingpin (fifthWheel.x - axle[2].x = %g m)", P(trailerAxleDistance), xf - x2);
        return 0;
    }
    double d6 = P(trailer_cgFraction) * kingpin_to_axle; /* kingpin to trailer CG */
    double d4 = kingpin_to_axle - d6;                     /* trailer CG to trailer axle */
    veh_init(v, NQ, P(gravity));
    double z1[NQ] = {1}, th1[NQ] = {0, 1}, ph1[NQ] = {0, 0, 1};
    double z2[NQ] = {1, xf, 0, -d6}, th2[NQ] = {0, 0, 0, 1}, ph2[NQ] = {0, 0, 0, 0, 1};
    veh_add_body(v, P(tractor_mass), P(tractor_pitchInertia), P(tractor_rollInertia), z1, th1, ph1);
    int trailer = veh_add_body(v, P(trailer_mass), P(trailer_pitchInertia), P(trailer_rollInertia),
                               z2, th2, ph2);
    v->kingpin_body = trailer;
    double x1 = s->d.r[R_axle_x(1)];
    for (int j = 1; j <= 3; j++) {
        int on_trailer = j == 3;
        double x = on_trailer ? -d4 : s->d.r[R_axle_x(j)];              /* on its body */
        double road_x = on_trailer ? x2 - P(trailerAxleDistance) : x; /* from the tractor CG */
        AxleSpec a = truck_axle(s, j, 5 + 2 * (j - 1), on_trailer ? trailer : 0, x, road_x - x1);
        veh_add_axle(v, &a);
    }
    return 1;
}

void truck_body_outputs(Slave *s, const Vehicle *v, const double dq[], const double qd[]) {
    const double *z2 = v->body_row[1][0]; /* the trailer CG's vertical motion over q */
    truck_write_body(s, R_tractor_z, dq[0], dq[1], dq[2], qd[0], qd[1], qd[2]);
    truck_write_body(s, R_trailer_z, veh_row_dot(z2, dq, v->n), dq[3], dq[4],
                     veh_row_dot(z2, qd, v->n), qd[3], qd[4]);
}
