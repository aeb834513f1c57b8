/* What a truck model (H20_44/model.c, HS20_44/model.c) provides to the shared truck glue. */
#ifndef TRUCK_H
#define TRUCK_H

#include "slave.h"

/* Describe the truck's bodies and axles from its parameters (veh_init, veh_add_body,
 * veh_add_axle). Returns 0 after writing a message naming the problem. */
int truck_build(const Slave *s, Vehicle *v, char *err, int errlen);

/* Write the body motion outputs; dq = q - q_static (flat road), qd = velocities. */
void truck_body_outputs(Slave *s, const Vehicle *v, const double dq[], const double qd[]);

/* Damper coefficient for a damping ratio: "critical" is that of one side's axle mass on its
 * spring, 2 sqrt(k m/2) (docs/model.md). */
double truck_damper(double damping_ratio, double spring, double axle_mass);

#endif
