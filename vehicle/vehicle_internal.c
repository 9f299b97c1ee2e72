/*
 * vehicle_internal.c — the static-equilibrium helpers of vehicle_internal.h.
 */
#include "vehicle_internal.h"

#include <math.h>
#include <string.h>

#include <sundials/sundials_dense.h>

void vi_plane_init(vi_plane *pl)
{
    memset(pl, 0, sizeof *pl);
}

void vi_plane_add(vi_plane *pl, double u, double v, double h)
{
    double row[3] = {1.0, u, v};
    for (int a = 0; a < 3; a++) {
        pl->rhs[a] += row[a] * h;
        for (int b = 0; b < 3; b++)
            pl->S[b][a] += row[a] * row[b]; /* column-major for SUNDIALS */
    }
}

int vi_plane_solve(vi_plane *pl, double abc[3])
{
    realtype *cols[3] = {pl->S[0], pl->S[1], pl->S[2]};
    sunindextype piv[3];
    if (SUNDlsMat_denseGETRF(cols, 3, 3, piv) != 0)
        return -1;
    memcpy(abc, pl->rhs, sizeof pl->rhs);
    SUNDlsMat_denseGETRS(cols, 3, piv, abc);
    return 0;
}

static double residual(const vi_equilibrium *q, const double *f, double *r)
{
    double nrm = 0.0;
    for (int k = 0; k < q->n; k++) {
        r[k] = f[q->acc[k]];
        nrm += (q->weight ? q->weight[k] : 1.0) * fabs(r[k]);
    }
    return nrm;
}

int vi_equilibrium_solve(const vi_equilibrium *q, int (*eval)(void *ctx, const double *y, double *ydot),
                         void *ctx, double *y, size_t ny, double *resid)
{
    const int n = q->n;
    if (n < 1 || n > VI_EQ_MAX || ny > VI_STATE_MAX)
        return 1;
    double f[VI_STATE_MAX], f2[VI_STATE_MAX], r0[VI_EQ_MAX];
    double J[VI_EQ_MAX][VI_EQ_MAX];
    realtype *cols[VI_EQ_MAX];
    sunindextype piv[VI_EQ_MAX];
    if (eval(ctx, y, f))
        return 1;
    double nrm = residual(q, f, r0);
    for (int it = 0; it < q->max_iter; it++) {
        if (nrm < q->tol)
            break;
        for (int k = 0; k < n; k++) {
            double save = y[q->idx[k]];
            y[q->idx[k]] = save + q->fd_step;
            int bad = eval(ctx, y, f2);
            y[q->idx[k]] = save;
            if (bad)
                return 1;
            for (int r = 0; r < n; r++)
                J[k][r] = (f2[q->acc[r]] - r0[r]) / q->fd_step; /* column-major: J[col][row] */
            cols[k] = J[k];
        }
        if (SUNDlsMat_denseGETRF(cols, n, n, piv) != 0) {
            /* no restoring stiffness (contacts lost): lower the body and try again */
            for (int k = 0; k < q->n_lower; k++)
                y[q->lower[k]] -= q->lower_step;
            if (eval(ctx, y, f))
                return 1;
            nrm = residual(q, f, r0);
            if (q->line_search)
                nrm = INFINITY; /* accept the next step whatever its residual */
            continue;
        }
        double dx[VI_EQ_MAX], save[VI_EQ_MAX];
        for (int k = 0; k < n; k++) {
            dx[k] = -r0[k];
            save[k] = y[q->idx[k]];
        }
        SUNDlsMat_denseGETRS(cols, n, piv, dx);
        for (int k = 0; k < n; k++)
            dx[k] = fmax(-q->max_step, fmin(q->max_step, dx[k]));
        if (!q->line_search) {
            for (int k = 0; k < n; k++)
                y[q->idx[k]] = save[k] + dx[k];
            if (eval(ctx, y, f))
                return 1;
            nrm = residual(q, f, r0);
            continue;
        }
        double lam = 1.0, best = nrm;
        for (int ls = 0; ls < 30; ls++, lam *= 0.5) {
            for (int k = 0; k < n; k++)
                y[q->idx[k]] = save[k] + lam * dx[k];
            if (eval(ctx, y, f))
                return 1;
            double n2 = residual(q, f, r0);
            if (n2 < best || !isfinite(best)) {
                best = n2;
                break;
            }
        }
        if (!(best < nrm) && isfinite(nrm))
            break; /* no further descent: keep the last accepted residual */
        nrm = best;
    }
    if (resid)
        *resid = nrm;
    return nrm < q->tol || nrm < q->accept ? 0 : 2;
}

tm_status vi_refuse_ground_friction(const tm_config *cfg, const char *model, const char *instead,
                                    tm_error *err)
{
    static const char *const keys[] = {"mu", "K"};
    for (size_t i = 0; i < 2; i++) {
        const char *where = NULL;
        if (tm_config_get(cfg, "ground", keys[i], &where))
            return tm_error_set(err, TM_EINVAL, "%s: [ground] %s is not used by the %s model: its tyres carry their "
                                "own friction (%s); remove it", where, keys[i], model, instead);
    }
    return TM_OK;
}

void vi_command_ramp(const tm_drive_request *req, tm_command *cmd)
{
    cmd->shape = TM_SHAPE_STEP;
    cmd->t_on = 0.0;
    cmd->t_full = req->ramp_time;
}
