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

/* Axle j (1-based) from its parameters axle[j].*: the model gives where it sits. */
AxleSpec truck_axle(const Slave *s, int j, int coord, int body, double x, double offset);

/* Write one body's six motion outputs, which the spec lists in a row from R index `first`
 * (z, pitch, roll, vz, pitchRate, rollRate). */
void truck_write_body(Slave *s, int first, double z, double pitch, double roll, double vz,
                      double pitch_rate, double roll_rate);

#endif
