/*
 * vehicle_internal.h — helpers the vehicle models share (not installed).
 *
 * Every model starts in static equilibrium on the road under its start pose: a first guess
 * from the least-squares plane through the road under its contacts (vi_plane_*), then
 * Newton iterations on its ride states with the velocities frozen (vi_equilibrium).
 */
#ifndef TERRAMC_VEHICLE_INTERNAL_H
#define TERRAMC_VEHICLE_INTERNAL_H

#include <stddef.h>

#include "terramc/vehicle.h"

/** Normal equations of the least-squares plane h = a + b u + c v (u, v: body coordinates of
 *  a contact relative to the ride reference, h: the road height under it). */
typedef struct vi_plane {
    double S[3][3], rhs[3];
} vi_plane;

void vi_plane_init(vi_plane *pl);
void vi_plane_add(vi_plane *pl, double u, double v, double h);
/** Solve for (a, b, c) with SUNDIALS' dense LU; -1 when the contacts do not span a plane. */
int vi_plane_solve(vi_plane *pl, double abc[3]);

/** Settings of the static-equilibrium Newton iteration. */
typedef struct vi_equilibrium {
    int n;               /**< unknowns (<= VI_EQ_MAX) */
    const int *idx;      /**< their indices in the state vector (heave, pitch, roll, ...) */
    const int *acc;      /**< indices of their accelerations in the derivative */
    const double *weight;/**< residual weights (NULL: 1) — e.g. angular accelerations times
                              a lever, to compare them with linear ones */
    double fd_step;      /**< finite-difference step of the Jacobian columns */
    double max_step;     /**< largest change of one unknown per iteration (the soil law is
                              stiff near zero sinkage) */
    int max_iter;
    double tol;          /**< converged when the weighted residual sum is below */
    double accept;       /**< after max_iter (or when no further descent), accept a residual
                              below this (INFINITY: accept the last iterate) */
    int line_search;     /**< halve the step until the residual falls (piecewise-smooth soil
                              memory) and stop when it no longer does */
    int n_lower;         /**< a singular Jacobian (contacts lost): lower these unknowns by */
    const int *lower;    /**<   lower_step and try again */
    double lower_step;
} vi_equilibrium;

#define VI_EQ_MAX 8
#define VI_STATE_MAX 64

/** Newton iterations on q->idx of y[0..ny-1] (ny <= VI_STATE_MAX) until the accelerations
 *  q->acc of eval(ctx, y, ydot) vanish. Returns 0 (converged or accepted), 1 when eval
 *  reports an invalid state, 2 when not converged; *resid (optional) gets the last
 *  weighted residual. */
int vi_equilibrium_solve(const vi_equilibrium *q, int (*eval)(void *ctx, const double *y, double *ydot),
                         void *ctx, double *y, size_t ny, double *resid);

/** A model whose tyres carry their own friction (the loader's Magic Formula, the .tir of the
 *  Ackermann vehicle) does not use the rigid ground's friction law: refuse [ground] mu and
 *  K (TM_EINVAL naming file:line and what to set instead) so that they are not silently
 *  ignored. */
tm_status vi_refuse_ground_friction(const tm_config *cfg, const char *model, const char *instead,
                                    tm_error *err);

#endif /* TERRAMC_VEHICLE_INTERNAL_H */
