/*
 * A truck as rigid bodies and wheel/axle sets on linear (small-angle) kinematics, with
 * suspension springs, dampers and interleaf friction, and tires that may lift
 * (docs/model.md). Pure numerics: no FMI here. A model (H20_44/model.c, HS20_44/model.c)
 * describes its geometry with veh_add_body / veh_add_axle; the engine does the rest.
 */
#ifndef VEHICLE_H
#define VEHICLE_H

#define VEH_MAX_COORD 12
#define VEH_MAX_BODIES 2
#define VEH_MAX_AXLES 5
#define VEH_MAX_WHEELS (2 * VEH_MAX_AXLES)
#define VEH_MAX_STATE (2 * VEH_MAX_COORD + VEH_MAX_WHEELS)

typedef struct {
    int n;                                   /* generalised coordinates */
    int n_bodies, n_axles, n_wheels;
    double M[VEH_MAX_COORD * VEH_MAX_COORD]; /* mass matrix (row major) */
    double Minv[VEH_MAX_COORD * VEH_MAX_COORD];
    double Qg[VEH_MAX_COORD];                /* generalised gravity forces */
    double gravity;
    /* bodies: vertical, pitch and roll of the CG as rows over q */
    double body_row[VEH_MAX_BODIES][3][VEH_MAX_COORD];
    double body_mass[VEH_MAX_BODIES];
    double body_inertia[VEH_MAX_BODIES][2];  /* pitch, roll */
    int kingpin_body;                        /* body joined by a kingpin (-1: none) */
    /* axles */
    int axle_coord[VEH_MAX_AXLES];           /* index of za; phia follows */
    int axle_body[VEH_MAX_AXLES];
    /* wheels (2j: left, 2j+1: right of axle j, counted from 0) */
    double G[VEH_MAX_WHEELS][VEH_MAX_COORD]; /* suspension compression c = G q */
    double H[VEH_MAX_WHEELS][VEH_MAX_COORD]; /* tire point vertical displacement = H q */
    double ks[VEH_MAX_WHEELS], cs[VEH_MAX_WHEELS];   /* spring, damper */
    double ff[VEH_MAX_WHEELS], kf[VEH_MAX_WHEELS];   /* friction slip force, stick stiffness */
    double kt[VEH_MAX_WHEELS], ct[VEH_MAX_WHEELS];   /* tire spring, damper */
    double offset[VEH_MAX_WHEELS];           /* contact point position relative to wheel 1 */
    /* static state on a flat road */
    double q_static[VEH_MAX_COORD];
    double c_static[VEH_MAX_WHEELS];
    double tire_static[VEH_MAX_WHEELS], susp_static[VEH_MAX_WHEELS];
    double kingpin_static;
} Vehicle;

/* Forces and accelerations at one state (compression positive). */
typedef struct {
    double tire[VEH_MAX_WHEELS], susp[VEH_MAX_WHEELS], fric[VEH_MAX_WHEELS];
    double comp[VEH_MAX_WHEELS];             /* suspension compression */
    int contact[VEH_MAX_WHEELS];
    double qdd[VEH_MAX_COORD];
    double kingpin;
} VehicleForces;

/* building a vehicle */
void veh_init(Vehicle *v, int n_coords, double gravity);
int veh_add_body(Vehicle *v, double mass, double pitch_inertia, double roll_inertia,
                 const double z_row[], const double pitch_row[], const double roll_row[]);
typedef struct {
    int coord;            /* index of the axle's vertical coordinate (roll is coord + 1) */
    int body;             /* body it hangs from */
    double x;             /* longitudinal position on that body, from its CG, forward positive */
    double mass, roll_inertia;
    double spring, damper, friction, friction_stiffness, tire, tire_damper;
    double spring_track, tire_track;  /* half distances left-right */
    double offset;        /* contact point position relative to wheel 1 (negative behind) */
} AxleSpec;
void veh_add_axle(Vehicle *v, const AxleSpec *a);
/* Mass matrix, its inverse, gravity, static state. Returns 0 or writes a message. */
int veh_finalize(Vehicle *v, char *err, int errlen);

/* state y = [q (n), qdot (n), friction force per wheel] */
int veh_state_size(const Vehicle *v);
int veh_equilibrium(const Vehicle *v, const double z_road[], double y[], char *err, int errlen);
void veh_forces(const Vehicle *v, const double y[], const double z_road[], const double dz_road[],
                VehicleForces *out);
/* n_sub RK4 substeps over h; road z(t) = z0 + dz (t - t0). Stops at the first substep whose
 * end state leaves the physically possible range (veh_check_range) and returns its number
 * (1-based), writing the reason; 0 when every substep stayed in range. */
int veh_integrate(const Vehicle *v, double y[], const double z0[], const double dz[], double h,
                  int n_sub, char *err, int errlen);

/* The physically possible range of a truck's state: a state outside it is a numerical
 * divergence (or a forged state), reported as such long before it overflows. The bounds are
 * far beyond what any road can cause in the model (an ISO class H road at 50 m/s, the worst
 * case of tests/test_extreme_physics.py, reaches 1.6 m of suspension deflection, 0.7 m of tire
 * compression and 41 m/s or rad/s) and beyond what any real truck survives; velocities are
 * bounded by the speed of sound. Returns 0 after naming the first quantity out of range. */
#define VEH_MAX_DEFLECTION 10.0  /* m: suspension deflection from static, tire compression */
#define VEH_MAX_LIFT 100.0       /* m: a tire point above the road */
#define VEH_MAX_VELOCITY 340.0   /* m/s and rad/s: vertical, pitch and roll rates */
int veh_check_range(const Vehicle *v, const double y[], const double z_road[], char *err,
                    int errlen);

/* RK4 stability of the model linearised about its stiffest states (every tire on the road;
 * the interleaf friction sticking, and sliding): 1 if a step h is inside RK4's stability
 * region for every mode. Otherwise 0, with the largest stable step and the configuration
 * that sets it in the message. */
int veh_rk4_stable(const Vehicle *v, double h, char *err, int errlen);

/* The structure of a vehicle (counts, indices, matrices) equals that of a reference built from
 * the same parameters: 1, or 0 with the first field that differs named. */
int veh_same(const Vehicle *a, const Vehicle *ref, char *err, int errlen);
double veh_row_dot(const double row[], const double x[], int n);

/* model state of a truck FMU: everything is plain data, copied when FMU states are saved */
typedef struct {
    Vehicle v;
    double y[VEH_MAX_STATE];
    double travel;        /* distance travelled since the start */
} ModelState;

typedef struct {
    int unused;
} ModelResources;

#endif
