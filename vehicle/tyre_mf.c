/*
 * tyre_mf.c — Magic Formula 5.2, pure lateral slip: side force Fy0 and self-aligning
 * torque Mz0 (docs/tyre.md; [P] Pacejka, Tire and Vehicle Dynamics, 3rd ed., §4.3.2).
 *
 * Side force ([P] eqs. 4.E19-4.E30 in MF 5.2 form):
 *     Fz0' = Fz0 LFZO,  dfz = (Fz - Fz0')/Fz0',  gamma_y = gamma LGAY
 *     SHy  = (PHY1 + PHY2 dfz) LHY + PHY3 gamma_y
 *     SVy  = Fz [(PVY1 + PVY2 dfz) LVY + (PVY3 + PVY4 dfz) gamma_y] LMUY
 *     alpha_y = alpha + SHy,  Cy = PCY1 LCY
 *     muy  = (PDY1 + PDY2 dfz)(1 - PDY3 gamma_y^2) LMUY,  Dy = muy Fz
 *     Ey   = (PEY1 + PEY2 dfz)(1 - (PEY3 + PEY4 gamma_y) sgn(alpha_y)) LEY   (<= 1)
 *     Ky   = PKY1 Fz0 sin(2 atan(Fz/(PKY2 Fz0 LFZO))) (1 - PKY3 |gamma_y|) LFZO LKY
 *     By   = Ky/(Cy Dy)
 *     Fy0  = Dy sin(Cy atan(By alpha_y - Ey (By alpha_y - atan(By alpha_y)))) + SVy
 * Aligning torque ([P] eqs. 4.E31-4.E47, MF 5.2 form; gamma_z = gamma LGAZ):
 *     Mz0  = -t Fy0 + Mzr
 *     t    = Dt cos(Ct atan(Bt alpha_t - Et (Bt alpha_t - atan(Bt alpha_t)))) cos(alpha)
 *     alpha_t = alpha + SHt,  SHt = QHZ1 + QHZ2 dfz + (QHZ3 + QHZ4 dfz) gamma_z
 *     Bt   = (QBZ1 + QBZ2 dfz + QBZ3 dfz^2)(1 + QBZ4 gamma_z + QBZ5 |gamma_z|
 *            + QBZ6 gamma_z^2) LKY/LMUY
 *     Ct   = QCZ1
 *     Dt   = Fz (QDZ1 + QDZ2 dfz)(1 + QDZ3 gamma_z + QDZ4 gamma_z^2) (R0/Fz0') LTR
 *     Et   = (QEZ1 + QEZ2 dfz + QEZ3 dfz^2)(1 + (QEZ4 + QEZ5 gamma_z)(2/pi) atan(Bt Ct alpha_t))
 *            (<= 1)
 *     Mzr  = Dr cos(atan(Br alpha_r)) cos(alpha),  alpha_r = alpha + SHf,  SHf = SHy + SVy/Ky
 *     Br   = QBZ9 LKY/LMUY + QBZ10 By Cy
 *     Dr   = Fz R0 [(QDZ6 + QDZ7 dfz) LRES + (QDZ8 + QDZ9 dfz) gamma_z
 *            + (QDZ10 + QDZ11 dfz) gamma_z |gamma_z|] LMUY
 * QBZ6, QDZ10 and QDZ11 are the 3rd-edition terms; with their default 0 the equations are
 * MF 5.2's. Assumptions: steady state (cos'(alpha) = cos(alpha), forward rolling Vcx > 0),
 * no turn slip, no inflation-pressure terms; the curvatures Ey and Et are limited to 1 as
 * [P] requires; Ky in SHf gets a 1e-9 N/rad guard so Ky = 0 does not divide by zero.
 * Equation numbers follow [P] 3rd ed. §4.3.2; docs/tyre.md repeats them with the units.
 * Sign convention (ISO W-axis, TNO .tir files): see include/terramc/tyre.h.
 */
#include "terramc/tyre.h"

#include <math.h>
#include <string.h>

static const double MF_PI = 3.14159265358979323846;

static double sgn(double x) { return (x > 0.0) - (x < 0.0); }

void tm_mf_params_default(tm_mf_params *p)
{
    if (!p)
        return;
    memset(p, 0, sizeof *p);
    strcpy(p->tyreside, "LEFT");
    p->lfzo = p->lcy = p->lmuy = p->ley = p->lky = p->lhy = p->lvy = 1.0;
    p->lgay = p->ltr = p->lres = p->lgaz = 1.0;
}

/* ------------------------------------------------------------- side force, [P] §4.3.2 */

/* Normalised load increment: dfz = (Fz - Fz0')/Fz0', Fz0' = Fz0 LFZO. [P] eq. 4.E2 */
static double mf_dfz(const tm_mf_params *p, double Fz)
{
    const double fz0p = p->fnomin * p->lfzo;
    return (Fz - fz0p) / fz0p;
}

/* Horizontal shift SHy = (PHY1 + PHY2 dfz) LHY + PHY3 gamma_y. [P] eq. 4.E27 */
static double mf_SHy(const tm_mf_params *p, double dfz, double gy)
{
    return (p->phy1 + p->phy2 * dfz) * p->lhy + p->phy3 * gy;
}

/* Vertical shift SVy = Fz [(PVY1 + PVY2 dfz) LVY + (PVY3 + PVY4 dfz) gamma_y] LMUY.
 * [P] eq. 4.E28-4.E29 */
static double mf_SVy(const tm_mf_params *p, double Fz, double dfz, double gy)
{
    return Fz * ((p->pvy1 + p->pvy2 * dfz) * p->lvy + (p->pvy3 + p->pvy4 * dfz) * gy) * p->lmuy;
}

/* Shape factor Cy = PCY1 LCY. [P] eq. 4.E21 */
static double mf_Cy(const tm_mf_params *p) { return p->pcy1 * p->lcy; }

/* Friction muy = (PDY1 + PDY2 dfz)(1 - PDY3 gamma_y^2) LMUY. [P] eq. 4.E23 */
static double mf_muy(const tm_mf_params *p, double dfz, double gy)
{
    return (p->pdy1 + p->pdy2 * dfz) * (1.0 - p->pdy3 * gy * gy) * p->lmuy;
}

/* Peak factor Dy = muy Fz. [P] eq. 4.E22 */
static double mf_Dy(double muy, double Fz) { return muy * Fz; }

/* Curvature Ey = (PEY1 + PEY2 dfz)(1 - (PEY3 + PEY4 gamma_y) sgn(alpha_y)) LEY, <= 1.
 * [P] eq. 4.E24 */
static double mf_Ey(const tm_mf_params *p, double dfz, double gy, double ay)
{
    const double e = (p->pey1 + p->pey2 * dfz) * (1.0 - (p->pey3 + p->pey4 * gy) * sgn(ay)) * p->ley;
    return e > 1.0 ? 1.0 : e;
}

/* Cornering stiffness Ky = PKY1 Fz0 sin(2 atan(Fz/(PKY2 Fz0 LFZO))) (1 - PKY3|gamma_y|) LFZO LKY.
 * [P] eq. 4.E25 (MF 5.2 form) */
static double mf_Ky(const tm_mf_params *p, double Fz, double gy)
{
    return p->pky1 * p->fnomin * sin(2.0 * atan(Fz / (p->pky2 * p->fnomin * p->lfzo))) *
           (1.0 - p->pky3 * fabs(gy)) * p->lfzo * p->lky;
}

/* Stiffness factor By = Ky/(Cy Dy). [P] eq. 4.E26 */
static double mf_By(double Ky, double Cy, double Dy)
{
    const double cd = Cy * Dy;
    return cd != 0.0 ? Ky / cd : 0.0;
}

/* Fy0 = Dy sin(Cy atan(By ay - Ey (By ay - atan(By ay)))) + SVy. [P] eq. 4.E19 */
static double mf_Fy0(double By, double Cy, double Dy, double Ey, double SVy, double ay)
{
    const double x = By * ay;
    return Dy * sin(Cy * atan(x - Ey * (x - atan(x)))) + SVy;
}

/* ---------------------------------------------------- aligning torque, [P] §4.3.2 */

/* Trail shift SHt = QHZ1 + QHZ2 dfz + (QHZ3 + QHZ4 dfz) gamma_z. [P] eq. 4.E35 */
static double mf_SHt(const tm_mf_params *p, double dfz, double gz)
{
    return p->qhz1 + p->qhz2 * dfz + (p->qhz3 + p->qhz4 * dfz) * gz;
}

/* Bt = (QBZ1 + QBZ2 dfz + QBZ3 dfz^2)(1 + QBZ4 gz + QBZ5|gz| + QBZ6 gz^2) LKY/LMUY. [P] eq. 4.E40 */
static double mf_Bt(const tm_mf_params *p, double dfz, double gz)
{
    return (p->qbz1 + p->qbz2 * dfz + p->qbz3 * dfz * dfz) *
           (1.0 + p->qbz4 * gz + p->qbz5 * fabs(gz) + p->qbz6 * gz * gz) * p->lky / p->lmuy;
}

/* Ct = QCZ1. [P] eq. 4.E41 */
static double mf_Ct(const tm_mf_params *p) { return p->qcz1; }

/* Dt = Fz (QDZ1 + QDZ2 dfz)(1 + QDZ3 gz + QDZ4 gz^2)(R0/Fz0') LTR. [P] eqs. 4.E42-4.E43 */
static double mf_Dt(const tm_mf_params *p, double Fz, double dfz, double gz)
{
    return Fz * (p->qdz1 + p->qdz2 * dfz) * (1.0 + p->qdz3 * gz + p->qdz4 * gz * gz) *
           (p->unloaded_radius / (p->fnomin * p->lfzo)) * p->ltr;
}

/* Et = (QEZ1 + QEZ2 dfz + QEZ3 dfz^2)(1 + (QEZ4 + QEZ5 gz)(2/pi) atan(Bt Ct alpha_t)), <= 1.
 * [P] eq. 4.E44 */
static double mf_Et(const tm_mf_params *p, double dfz, double gz, double Bt, double Ct,
                    double at)
{
    const double e = (p->qez1 + p->qez2 * dfz + p->qez3 * dfz * dfz) *
                     (1.0 + (p->qez4 + p->qez5 * gz) * (2.0 / MF_PI) * atan(Bt * Ct * at));
    return e > 1.0 ? 1.0 : e;
}

/* Pneumatic trail t = Dt cos(Ct atan(Bt at - Et (Bt at - atan(Bt at)))) cos(alpha). [P] eq. 4.E33 */
static double mf_trail(double Bt, double Ct, double Dt, double Et, double at, double alpha)
{
    const double x = Bt * at;
    return Dt * cos(Ct * atan(x - Et * (x - atan(x)))) * cos(alpha);
}

/* Residual shift SHf = SHy + SVy/Ky. [P] eq. 4.E38 */
static double mf_SHf(double SHy, double SVy, double Ky)
{
    const double k = Ky + (Ky < 0.0 ? -1e-9 : 1e-9);
    return SHy + SVy / k;
}

/* Br = QBZ9 LKY/LMUY + QBZ10 By Cy. [P] eq. 4.E45 */
static double mf_Br(const tm_mf_params *p, double By, double Cy)
{
    return p->qbz9 * p->lky / p->lmuy + p->qbz10 * By * Cy;
}

/* Dr = Fz R0 [(QDZ6 + QDZ7 dfz) LRES + (QDZ8 + QDZ9 dfz) gz + (QDZ10 + QDZ11 dfz) gz|gz|] LMUY.
 * [P] eq. 4.E47 */
static double mf_Dr(const tm_mf_params *p, double Fz, double dfz, double gz)
{
    return Fz * p->unloaded_radius *
           ((p->qdz6 + p->qdz7 * dfz) * p->lres + (p->qdz8 + p->qdz9 * dfz) * gz +
            (p->qdz10 + p->qdz11 * dfz) * gz * fabs(gz)) *
           p->lmuy;
}

/* Mzr = Dr cos(atan(Br alpha_r)) cos(alpha). [P] eq. 4.E36 (Cr = 1 in MF 5.2) */
static double mf_Mzr(double Br, double Dr, double ar, double alpha)
{
    return Dr * cos(atan(Br * ar)) * cos(alpha);
}

/* Mz0 = -t Fy0 + Mzr. [P] eq. 4.E31 */
static double mf_Mz0(double t, double Fy0, double Mzr) { return -t * Fy0 + Mzr; }

tm_status tm_mf_lateral(const tm_mf_params *p, double Fz, double alpha, double gamma,
                        tm_mf_out *out)
{
    if (!p || !out)
        return TM_EINVAL;
    memset(out, 0, sizeof *out);
    if (!isfinite(Fz) || !isfinite(alpha) || !isfinite(gamma))
        return TM_EINVAL;
    if (!(p->fnomin * p->lfzo > 0.0) || p->pky2 == 0.0 || p->lmuy == 0.0 ||
        !isfinite(p->fnomin * p->lfzo))
        return TM_EINVAL;
    if (Fz <= 0.0)
        return TM_OK; /* off the ground: no force, no torque */

    const double gy = gamma * p->lgay, gz = gamma * p->lgaz;
    out->dfz = mf_dfz(p, Fz);
    out->SHy = mf_SHy(p, out->dfz, gy);
    out->SVy = mf_SVy(p, Fz, out->dfz, gy);
    out->alpha_y = alpha + out->SHy;
    out->Cy = mf_Cy(p);
    out->muy = mf_muy(p, out->dfz, gy);
    out->Dy = mf_Dy(out->muy, Fz);
    out->Ey = mf_Ey(p, out->dfz, gy, out->alpha_y);
    out->Ky = mf_Ky(p, Fz, gy);
    out->By = mf_By(out->Ky, out->Cy, out->Dy);
    out->Fy0 = mf_Fy0(out->By, out->Cy, out->Dy, out->Ey, out->SVy, out->alpha_y);

    out->SHt = mf_SHt(p, out->dfz, gz);
    out->alpha_t = alpha + out->SHt;
    out->Bt = mf_Bt(p, out->dfz, gz);
    out->Ct = mf_Ct(p);
    out->Dt = mf_Dt(p, Fz, out->dfz, gz);
    out->Et = mf_Et(p, out->dfz, gz, out->Bt, out->Ct, out->alpha_t);
    out->t = mf_trail(out->Bt, out->Ct, out->Dt, out->Et, out->alpha_t, alpha);
    out->SHf = mf_SHf(out->SHy, out->SVy, out->Ky);
    out->alpha_r = alpha + out->SHf;
    out->Br = mf_Br(p, out->By, out->Cy);
    out->Dr = mf_Dr(p, Fz, out->dfz, gz);
    out->Mzr = mf_Mzr(out->Br, out->Dr, out->alpha_r, alpha);
    out->Mz0 = mf_Mz0(out->t, out->Fy0, out->Mzr);
    return TM_OK;
}
