/*
 * iri.c — International Roughness Index of a longitudinal profile (docs/road.md §5).
 *
 * What it models: the "golden car" of the International Road Roughness Experiment, a
 * quarter car driven at V = 80 km/h over one wheel track ([Sayers 1995] "On the calculation
 * of International Roughness Index from longitudinal road profile", TRR 1501; ASTM E1926;
 * World Bank Technical Paper 46, Sayers, Gillespie, Queiroz 1986). Per unit sprung mass,
 * with zs, zu the sprung and unsprung heights and y(t) the (smoothed) road height:
 *
 *     zs'' = -c (zs' - zu') - k2 (zs - zu)                                   (1)
 *     mu zu'' = c (zs' - zu') + k2 (zs - zu) - k1 (zu - y)                    (2)
 *
 *     k1 = 653 s^-2 (tyre), k2 = 63.3 s^-2 (suspension), mu = 0.15 (unsprung/sprung
 *     mass), c = 6.0 s^-1 (damper), V = 80/3.6 m/s  ([Sayers 1995]; ASTM E1926 §7)
 *
 *     IRI = (1/L) * integral over the run of |zs' - zu'| dt   [m/m]           (3)
 *
 * with L the length travelled. Gravity and static deflections drop out (linear model).
 *
 * Steps:
 *  1. Tyre enveloping (ASTM E1926): a moving average of k = max(1, round(0.25 m / dx))
 *     samples, p_j = (z_j + ... + z_{j+k-1}) / k, j = 0..n-k; the run covers the smoothed
 *     profile, L = (n - k) dx.
 *  2. The road between samples is linear in x (the standard's constant-slope assumption);
 *     time t = x / V, so y(t) is piecewise linear with a slope jump at every sample.
 *  3. Initialisation (the standard's convention): the car starts in steady state on the
 *     slope s0 = (p(11 m) - p(0)) / 11 m, i.e. zs = zu = p_0 and zs' = zu' = V s0. (The
 *     standard's slope formulation writes this Z1 = Z3 = s0, Z2 = Z4 = 0; we take s0 from
 *     the smoothed profile, at the sample nearest 11 m, dividing by that sample's distance.)
 *     The model is linear and a ramp is an exact steady state of (1)-(2) (zs = zu = y), so
 *     subtracting the line p_0 + s0 x from the road and from the initial state changes
 *     neither zs - zu nor zs' - zu': we integrate the detrended road from the zero state.
 *     A ramp therefore gives IRI = 0 exactly, whatever its slope.
 *  4. Normalisation: the model is linear, so the detrended road is scaled by a power of
 *     two (exact) to make its largest slope lie in [1, 2), and the IRI is scaled back.
 *     CVODE sees the same numbers whatever the units or size of the profile.
 *  5. Integration: SUNDIALS CVODE (Adams-Moulton, fixed-point iteration: the problem is
 *     not stiff, eigenvalues -2.6 +- 7.3i and -20.4 +- 64.4i s^-1, i.e. body 1.2 Hz and
 *     wheel hop 10.8 Hz), with a stop time at every sample so no step straddles a slope
 *     jump. States [zs, zs', zu, w], w = zu' - (k1/mu) Y(t), Y(t) = integral_0^t y dt
 *     (exact: piecewise quadratic), so that (2) reads
 *         zu' = w + (k1/mu) Y,   w' = [c (zs' - zu') + k2 (zs - zu) - k1 zu] / mu.
 *     Why: with zu' as a state the road enters zu'' directly and the slope jumps make the
 *     second derivative of the solution jump at every sample, which CVODE's multistep
 *     history survives only by cutting the step; with w the first derivative that jumps
 *     is the third. Measured on 400 m profiles: about half the steps and 10x the accuracy.
 *  6. The integral (3): CVODE's root finding stops at every zero of u = zs' - zu'; between
 *     two zeros u keeps its sign, so the integral of |u| there is |delta (zs - zu)|,
 *     exact up to the ODE solution itself (no quadrature of a kinked integrand).
 *
 * Tolerances: absolute only (a relative tolerance would loosen with the height of hills,
 * which the car follows without responding): 1e-7 x sigma x (1 m for heights, V for
 * velocities), sigma = RMS slope of the road after removing its 20 m running-mean slope
 * (the part of the slope the car responds to; IRI is of the order of sigma), at least
 * 1e-9 x the largest slope. Against an exact transition-matrix solution (tests/test_iri.c)
 * the IRI is within 1e-6 relative for 0.01 m <= dx <= 0.25 m on ISO 8608, measured-like
 * and hilly profiles (measured <= 2e-7). A 400 m profile at dx = 0.05 m takes about
 * 30-50 ms (4-5 CVODE steps per sample).
 *
 * Difference from the standard's reference program: it advances a transition matrix
 * sample by sample and averages |zs' - zu'| / V at the samples (a rectangle rule); here
 * (3) is integrated exactly between samples. On ISO 8608 class C and measured-like
 * profiles the two differ by ~1e-5 at dx = 0.05 m, ~1e-4 at 0.1 m, ~1e-3 at 0.25-0.3 m.
 *
 * Limits (our choice): 0 < dx <= 1 m (coarser samples cannot carry the ~2 m wheel-hop
 * wavelength); the smoothed profile must reach at least one sample past 11 m, i.e.
 * n >= round(11/dx) + k + 1 samples (about 11.25 m); finite heights whose smoothed and
 * detrended values do not overflow.
 */
#include "terramc/terrain.h"

#include <cvode/cvode.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>
#include <sunnonlinsol/sunnonlinsol_fixedpoint.h>

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* Golden-car constants per unit sprung mass ([Sayers 1995], ASTM E1926). */
#define IRI_K1 653.0           /* tyre stiffness / sprung mass [s^-2] */
#define IRI_K2 63.3            /* suspension stiffness / sprung mass [s^-2] */
#define IRI_MU 0.15            /* unsprung / sprung mass [-] */
#define IRI_C 6.0              /* damping / sprung mass [s^-1] */
#define IRI_SPEED (80.0 / 3.6) /* simulated speed [m/s] */
#define IRI_BASE 0.25          /* moving-average base length [m] */
#define IRI_INIT_LENGTH 11.0   /* initial-slope length [m] */

#define IRI_DX_MAX 1.0         /* largest sample interval accepted [m] (our choice) */
#define IRI_TOL 1e-7           /* absolute tolerance / roughness scale */
#define IRI_HP_LENGTH 20.0     /* window of the running mean slope for the scale [m] */
#define IRI_RESYNC 256         /* moving-average running sum recomputed every so many */

/* The road as CVODE sees it: detrended, normalised smoothed heights y[0..ns-1] at
 * t_j = j*h. */
typedef struct iri_road {
    const double *y; /* heights [m / 2^scale_exp] */
    double h;        /* time step between samples, dx / V [s] */
    size_t j;        /* current interval [t_j, t_{j+1}] */
    double yint_j;   /* Y(t_j) = integral_0^{t_j} y dt [m s] */
    char msg[256];   /* last CVODE error message */
} iri_road;

/* Y(t) on the current interval (exact for the piecewise-linear road). */
static double iri_road_integral(const iri_road *road, double t)
{
    const double tau = t - (double)road->j * road->h;
    const double y0 = road->y[road->j];
    const double b = (road->y[road->j + 1] - y0) / road->h;
    return road->yint_j + tau * (y0 + 0.5 * b * tau);
}

/* State [zs, zs', zu, w] with zu' = w + (k1/mu) Y(t). */
static int iri_rhs(sunrealtype t, N_Vector state, N_Vector dstate, void *data)
{
    const iri_road *road = data;
    const double *x = N_VGetArrayPointer(state);
    double *d = N_VGetArrayPointer(dstate);
    const double vu = x[3] + (IRI_K1 / IRI_MU) * iri_road_integral(road, t);
    const double fs = IRI_C * (x[1] - vu) + IRI_K2 * (x[0] - x[2]); /* suspension force */
    d[0] = x[1];
    d[1] = -fs;
    d[2] = vu;
    d[3] = (fs - IRI_K1 * x[2]) / IRI_MU;
    return 0;
}

/* Root function: the suspension velocity u = zs' - zu'. */
static int iri_root(sunrealtype t, N_Vector state, sunrealtype *g, void *data)
{
    const iri_road *road = data;
    const double *x = N_VGetArrayPointer(state);
    g[0] = x[1] - (x[3] + (IRI_K1 / IRI_MU) * iri_road_integral(road, t));
    return 0;
}

/* Keep CVODE silent; remember the last error for the tm_error message. */
static void iri_cvode_message(int code, const char *module, const char *function, char *msg,
                              void *data)
{
    (void)module;
    iri_road *road = data;
    if (code < 0 || road->msg[0] == '\0')
        snprintf(road->msg, sizeof road->msg, "%s: %s", function ? function : "CVODE",
                 msg ? msg : "");
}

/* TM_ESOLVER naming the CVODE flag (CVodeGetReturnFlagName returns malloc'ed text). */
static tm_status iri_solver_error(tm_error *err, const char *what, int flag, double t,
                                  const iri_road *road)
{
    char *name = CVodeGetReturnFlagName(flag);
    tm_status st = tm_error_set(err, TM_ESOLVER,
                                "tm_iri: %s failed at t = %.6g s (x = %.6g m): %s%s%s", what,
                                t, t * IRI_SPEED, name ? name : "unknown CVODE flag",
                                road->msg[0] ? "; " : "", road->msg);
    free(name);
    return st;
}

/* Moving average of k samples, relative to z[0]: p[j] = mean(z[j..j+k-1]) - z[0]. */
static void iri_smooth(const double *z, size_t n, size_t k, double *p)
{
    const size_t ns = n - k + 1;
    const double z0 = z[0];
    double sum = 0.0;
    for (size_t j = 0; j < ns; j++) {
        if (j % IRI_RESYNC == 0) { /* fresh sum: no drift of the running sum */
            sum = 0.0;
            for (size_t i = 0; i < k; i++)
                sum += z[j + i] - z0;
        } else {
            sum += (z[j + k - 1] - z0) - (z[j - 1] - z0);
        }
        p[j] = sum / (double)k;
    }
}

/* Largest |slope| of y [-] (0 for a constant y). */
static double iri_max_slope(const double *y, size_t ns, double dx)
{
    double smax = 0.0;
    for (size_t j = 0; j + 1 < ns; j++)
        smax = fmax(smax, fabs(y[j + 1] - y[j]) / dx);
    return smax;
}

/* Roughness scale [-]: RMS of the slope minus its running mean over ~IRI_HP_LENGTH (hills
 * are removed: the car follows them). y must be normalised (slopes of order 1). */
static double iri_roughness_scale(const double *y, size_t ns, double dx)
{
    const size_t nslopes = ns - 1;
    size_t half = (size_t)lround(0.5 * IRI_HP_LENGTH / dx);
    if (2 * half + 1 > nslopes)
        half = (nslopes - 1) / 2;
    double ss = 0.0;
    size_t count = 0;
    for (size_t j = half; j + half < nslopes; j++) {
        const double s = (y[j + 1] - y[j]) / dx;
        const double mean = (y[j + half + 1] - y[j - half]) / ((double)(2 * half + 1) * dx);
        ss += (s - mean) * (s - mean);
        count++;
    }
    return count ? sqrt(ss / (double)count) : 0.0;
}

tm_status tm_iri(const double *z, size_t n, double dx, double *iri, tm_error *err)
{
    tm_error_clear(err);
    if (iri)
        *iri = NAN;
    if (!z)
        return tm_error_set(err, TM_EINVAL, "tm_iri: profile pointer z is NULL");
    if (!iri)
        return tm_error_set(err, TM_EINVAL, "tm_iri: result pointer iri is NULL");
    if (!(dx > 0.0 && dx <= IRI_DX_MAX)) /* also rejects NaN */
        return tm_error_set(err, TM_EINVAL,
                            "tm_iri: sample interval dx = %g m is outside (0, %g] m", dx,
                            IRI_DX_MAX);

    /* Sizes as doubles first: no overflow for tiny dx. */
    const double k_d = fmax(1.0, round(IRI_BASE / dx));
    const double a_d = fmax(1.0, round(IRI_INIT_LENGTH / dx));
    const double nmin_d = a_d + k_d + 1.0;
    if ((double)n < nmin_d)
        return tm_error_set(err, TM_EINVAL,
                            "tm_iri: profile of n = %zu samples at dx = %g m (%.4g m) is too "
                            "short: IRI needs 11 m of initialisation plus the 0.25 m moving "
                            "average, n >= %.0f samples (%.4g m)",
                            n, dx, n > 0 ? (double)(n - 1) * dx : 0.0, nmin_d,
                            (nmin_d - 1.0) * dx);
    double zmax = 0.0;
    for (size_t i = 0; i < n; i++) {
        if (!isfinite(z[i]))
            return tm_error_set(err, TM_EINVAL, "tm_iri: z[%zu] = %g is not finite", i, z[i]);
        zmax = fmax(zmax, fabs(z[i]));
    }

    const size_t k = (size_t)k_d, a = (size_t)a_d, ns = n - k + 1;
    double *y = malloc(ns * sizeof *y);
    if (!y)
        return tm_error_set(err, TM_ENOMEM, "tm_iri: cannot allocate %zu bytes",
                            ns * sizeof *y);

    /* Steps 1-3: smooth; detrend with the standard's initial slope. */
    iri_smooth(z, n, k, y);
    const double p0 = y[0];
    const double s0 = (y[a] - y[0]) / ((double)a * dx);
    int finite = 1;
    for (size_t j = 0; j < ns; j++) {
        y[j] -= p0 + s0 * ((double)j * dx);
        finite &= isfinite(y[j]) != 0;
    }
    const double smax = iri_max_slope(y, ns, dx);
    if (!finite || !isfinite(smax)) {
        free(y);
        return tm_error_set(err, TM_EINVAL,
                            "tm_iri: heights up to %g m overflow when the profile is "
                            "smoothed and detrended; scale the profile down",
                            zmax);
    }

    /* Step 4: scale by a power of two (exact) so that the largest slope is in [1, 2). */
    const int scale_exp = smax > 0.0 ? ilogb(smax) : 0;
    for (size_t j = 0; j < ns; j++)
        y[j] = ldexp(y[j], -scale_exp);
    /* Roughness below 1e-9 of the largest slope is rounding noise of the detrending. */
    const double sigma = fmax(iri_roughness_scale(y, ns, dx), 1e-9);
    iri_road road = {.y = y, .h = dx / IRI_SPEED, .j = 0, .yint_j = 0.0};
    road.msg[0] = '\0';

    tm_status st = TM_OK;
    SUNContext ctx = NULL;
    N_Vector state = NULL, abstol = NULL;
    SUNNonlinearSolver nls = NULL;
    void *mem = NULL;
    const double *x = NULL;
    double *at = NULL;
    double sum = 0.0, r_last = 0.0, t = 0.0;
    int flag;

    if (SUNContext_Create(NULL, &ctx) != 0 || !ctx) {
        ctx = NULL;
        st = tm_error_set(err, TM_ENOMEM, "tm_iri: SUNContext_Create failed");
        goto done;
    }
    state = N_VNew_Serial(4, ctx);
    abstol = N_VNew_Serial(4, ctx);
    mem = CVodeCreate(CV_ADAMS, ctx);
    if (!state || !abstol || !mem) {
        st = tm_error_set(err, TM_ENOMEM, "tm_iri: cannot allocate the CVODE solver");
        goto done;
    }
    N_VConst(0.0, state); /* steady state on the initial slope, after detrending */
    at = N_VGetArrayPointer(abstol);
    at[0] = at[2] = IRI_TOL * sigma * 1.0;       /* heights [m], normalised */
    at[1] = at[3] = IRI_TOL * sigma * IRI_SPEED; /* velocities [m/s], normalised */

    if ((flag = CVodeSetErrHandlerFn(mem, iri_cvode_message, &road)) != CV_SUCCESS) {
        st = iri_solver_error(err, "CVodeSetErrHandlerFn", flag, 0.0, &road);
        goto done;
    }
    if ((flag = CVodeInit(mem, iri_rhs, 0.0, state)) != CV_SUCCESS) {
        st = iri_solver_error(err, "CVodeInit", flag, 0.0, &road);
        goto done;
    }
    if ((flag = CVodeSVtolerances(mem, 0.0, abstol)) != CV_SUCCESS) {
        st = iri_solver_error(err, "CVodeSVtolerances", flag, 0.0, &road);
        goto done;
    }
    if ((flag = CVodeSetUserData(mem, &road)) != CV_SUCCESS) {
        st = iri_solver_error(err, "CVodeSetUserData", flag, 0.0, &road);
        goto done;
    }
    if ((flag = CVodeRootInit(mem, 1, iri_root)) != CV_SUCCESS) {
        st = iri_solver_error(err, "CVodeRootInit", flag, 0.0, &road);
        goto done;
    }
    /* u is identically 0 on flat or ramp stretches: that is not an error. */
    if ((flag = CVodeSetNoInactiveRootWarn(mem)) != CV_SUCCESS) {
        st = iri_solver_error(err, "CVodeSetNoInactiveRootWarn", flag, 0.0, &road);
        goto done;
    }
    nls = SUNNonlinSol_FixedPoint(state, 0, ctx);
    if (!nls) {
        st = tm_error_set(err, TM_ENOMEM, "tm_iri: cannot allocate the CVODE solver");
        goto done;
    }
    if ((flag = CVodeSetNonlinearSolver(mem, nls)) != CV_SUCCESS) {
        st = iri_solver_error(err, "CVodeSetNonlinearSolver", flag, 0.0, &road);
        goto done;
    }

    /* Steps 5-6: interval by interval; sum |delta(zs - zu)| between zeros of u. */
    x = N_VGetArrayPointer(state);
    for (size_t j = 0; j + 1 < ns; j++) {
        if (j > 0) /* Y(t_j) exactly: trapezoid of the linear piece j-1 */
            road.yint_j += 0.5 * road.h * (y[j - 1] + y[j]);
        road.j = j;
        const double tstop = (double)(j + 1) * road.h;
        if ((flag = CVodeSetStopTime(mem, tstop)) != CV_SUCCESS) {
            st = iri_solver_error(err, "CVodeSetStopTime", flag, t, &road);
            goto done;
        }
        for (;;) {
            flag = CVode(mem, tstop, state, &t, CV_NORMAL);
            if (flag < 0) {
                st = iri_solver_error(err, "CVode", flag, t, &road);
                goto done;
            }
            if (flag != CV_ROOT_RETURN)
                break; /* reached tstop */
            const double r = x[0] - x[2];
            sum += fabs(r - r_last);
            r_last = r;
        }
    }
    sum += fabs((x[0] - x[2]) - r_last);
    *iri = ldexp(sum / ((double)(ns - 1) * dx), scale_exp);

done:
    CVodeFree(&mem);
    if (nls)
        SUNNonlinSolFree(nls);
    if (abstol)
        N_VDestroy(abstol);
    if (state)
        N_VDestroy(state);
    if (ctx)
        SUNContext_Free(&ctx);
    free(y);
    return st;
}
