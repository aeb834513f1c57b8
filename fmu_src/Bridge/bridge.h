/* State of the Bridge FMU (model.c): a simply supported beam by modal superposition.
 * Included by slave.h after model_vars.h, which defines N_WHEELS and MAX_MODES. */
#ifndef BRIDGE_H
#define BRIDGE_H

/* What changes while it runs: modal coordinates (mid-amplitude of mode n, downward
 * positive) and their rates. Plain data, so FMU states are copies. */
typedef struct {
    double q[MAX_MODES];
    double qd[MAX_MODES];
} ModelState;

/* Derived from the parameters by model_initialize, read-only while running. */
typedef struct {
    int n_modes;
    double span, ei, mass, zeta, x_left;
    double omega[MAX_MODES];   /* natural circular frequencies */
    double gain;               /* modal load per unit force: 2 / (m L) */
} ModelResources;

#endif
