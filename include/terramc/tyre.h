/*
 * terramc/tyre.h — the vehicle module's tyre sub-API: Magic Formula 5.2 pure lateral slip
 * (side force Fy0 and self-aligning torque Mz0) with parameters from a .tir property file.
 *
 * Model (docs/tyre.md): [P] = H.B. Pacejka, *Tire and Vehicle Dynamics*, 3rd ed., §4.3.2,
 * in the MF-Tyre 5.2 form (camber terms gamma_y = gamma LGAY, gamma_z = gamma LGAZ; the
 * 3rd-edition extension terms QBZ6, QDZ10, QDZ11 are read and default to 0, which gives
 * MF 5.2 exactly). Steady state: cos'(alpha) = cos(alpha), no turn slip, no pressure terms.
 *
 * Sign convention: ISO 8855 / TYDEX W-axis system, as in TNO-style .tir files — x forward
 * along the wheel heading, y to the left, z up; slip angle alpha = atan(Vcy / |Vcx|) of
 * the contact-centre velocity; camber gamma positive when the wheel top leans to the left
 * (+y). With such files (PKY1 < 0, PDY1 > 0) a positive slip angle gives a negative side
 * force (Ky < 0), and the self-aligning torque Mz0 = -t Fy0 + Mzr is positive at small
 * positive slip: it yaws the wheel towards its velocity, i.e. it reduces alpha.
 *
 * Units: SI throughout (N, m, rad, N m). docs/tyre.md lists the equations and the .tir
 * subset. The reader never prints; every failure fills tm_error with "file:line: ...".
 */
#ifndef TERRAMC_TYRE_H
#define TERRAMC_TYRE_H

#include "terramc/core.h"

#ifdef __cplusplus
extern "C" {
#endif

/**
 * Magic Formula 5.2 parameters for pure lateral slip and aligning torque. Field names are
 * the .tir keys in lower case. Defaults (tm_mf_params_default): scaling factors 1, every
 * other coefficient 0; the essential keys FNOMIN, UNLOADED_RADIUS, PCY1, PDY1, PKY1, PKY2,
 * QBZ1, QCZ1, QDZ1 have no default and must be in a .tir file.
 */
typedef struct tm_mf_params {
    /* [MODEL] */
    int fittyp;                /**< FITTYP, model identifier (informative; 6 = MF 5.x) [-] */
    char tyreside[16];         /**< TYRESIDE, side the data were measured on ("LEFT") */
    /* [DIMENSION] */
    double unloaded_radius;    /**< UNLOADED_RADIUS R0, free tyre radius [m] (essential) */
    double width;              /**< WIDTH, nominal section width [m] */
    /* [VERTICAL] */
    double fnomin;             /**< FNOMIN Fz0, nominal wheel load [N] (essential) */
    double vertical_stiffness; /**< VERTICAL_STIFFNESS, tyre vertical stiffness [N/m] */
    double vertical_damping;   /**< VERTICAL_DAMPING, tyre vertical damping [N s/m] */
    /* [SCALING_COEFFICIENTS] (all [-], default 1) */
    double lfzo;   /**< LFZO, scale of the nominal load Fz0 */
    double lcy;    /**< LCY, scale of the lateral shape factor Cy */
    double lmuy;   /**< LMUY, scale of the lateral peak friction muy */
    double ley;    /**< LEY, scale of the lateral curvature Ey */
    double lky;    /**< LKY, scale of the cornering stiffness Ky */
    double lhy;    /**< LHY, scale of the horizontal shift SHy */
    double lvy;    /**< LVY, scale of the vertical shift SVy */
    double lgay;   /**< LGAY, scale of camber for Fy (gamma_y = gamma LGAY) */
    double ltr;    /**< LTR, scale of the pneumatic trail peak Dt */
    double lres;   /**< LRES, scale of the residual torque offset Dr */
    double lgaz;   /**< LGAZ, scale of camber for Mz (gamma_z = gamma LGAZ) */
    /* [LATERAL_COEFFICIENTS] */
    double pcy1;   /**< PCY1, shape factor Cy [-] (essential) */
    double pdy1;   /**< PDY1, lateral friction muy at Fz0 [-] (essential) */
    double pdy2;   /**< PDY2, variation of muy with load dfz [-] */
    double pdy3;   /**< PDY3, variation of muy with camber squared [1/rad^2] */
    double pey1;   /**< PEY1, lateral curvature Ey at Fz0 [-] */
    double pey2;   /**< PEY2, variation of Ey with load [-] */
    double pey3;   /**< PEY3, asymmetry of Ey (sign of alpha_y) [-] */
    double pey4;   /**< PEY4, variation of the Ey asymmetry with camber [1/rad] */
    double pky1;   /**< PKY1, maximum of Ky/Fz0 [1/rad] (essential; < 0 in ISO files) */
    double pky2;   /**< PKY2, load at which Ky peaks, in units of Fz0 [-] (essential, != 0) */
    double pky3;   /**< PKY3, variation of Ky/Fz0 with |camber| [1/rad] */
    double phy1;   /**< PHY1, horizontal shift SHy at Fz0 [rad] */
    double phy2;   /**< PHY2, variation of SHy with load [rad] */
    double phy3;   /**< PHY3, variation of SHy with camber [-] */
    double pvy1;   /**< PVY1, vertical shift SVy/Fz at Fz0 [-] */
    double pvy2;   /**< PVY2, variation of SVy/Fz with load [-] */
    double pvy3;   /**< PVY3, variation of SVy/Fz with camber [1/rad] */
    double pvy4;   /**< PVY4, variation of SVy/Fz with camber and load [1/rad] */
    /* [ALIGNING_COEFFICIENTS] */
    double qbz1;   /**< QBZ1, trail slope factor Bt at Fz0 [-] (essential) */
    double qbz2;   /**< QBZ2, variation of Bt with load [-] */
    double qbz3;   /**< QBZ3, variation of Bt with load squared [-] */
    double qbz4;   /**< QBZ4, variation of Bt with camber [1/rad] */
    double qbz5;   /**< QBZ5, variation of Bt with |camber| [1/rad] */
    double qbz6;   /**< QBZ6, variation of Bt with camber squared [1/rad^2] ([P] 3rd ed.) */
    double qbz9;   /**< QBZ9, slope factor Br of the residual torque [-] */
    double qbz10;  /**< QBZ10, slope factor Br of the residual torque, per By Cy [-] */
    double qcz1;   /**< QCZ1, shape factor Ct of the trail [-] (essential) */
    double qdz1;   /**< QDZ1, peak trail Dt/R0 at Fz0 [-] (essential) */
    double qdz2;   /**< QDZ2, variation of the peak trail with load [-] */
    double qdz3;   /**< QDZ3, variation of the peak trail with camber [1/rad] */
    double qdz4;   /**< QDZ4, variation of the peak trail with camber squared [1/rad^2] */
    double qdz6;   /**< QDZ6, residual torque Dr/(Fz R0) at Fz0 [-] */
    double qdz7;   /**< QDZ7, variation of Dr with load [-] */
    double qdz8;   /**< QDZ8, variation of Dr with camber [1/rad] */
    double qdz9;   /**< QDZ9, variation of Dr with camber and load [1/rad] */
    double qdz10;  /**< QDZ10, variation of Dr with camber |camber| [1/rad^2] ([P] 3rd ed.) */
    double qdz11;  /**< QDZ11, variation of Dr with camber |camber| and load [1/rad^2] */
    double qez1;   /**< QEZ1, trail curvature Et at Fz0 [-] */
    double qez2;   /**< QEZ2, variation of Et with load [-] */
    double qez3;   /**< QEZ3, variation of Et with load squared [-] */
    double qez4;   /**< QEZ4, variation of Et with the sign of the slip [-] */
    double qez5;   /**< QEZ5, variation of Et with camber and slip sign [1/rad] */
    double qhz1;   /**< QHZ1, trail horizontal shift SHt at Fz0 [rad] */
    double qhz2;   /**< QHZ2, variation of SHt with load [rad] */
    double qhz3;   /**< QHZ3, variation of SHt with camber [-] */
    double qhz4;   /**< QHZ4, variation of SHt with camber and load [-] */
} tm_mf_params;

/** The MF 5.2 defaults: scaling factors 1, all other coefficients 0, tyreside "LEFT". */
void tm_mf_params_default(tm_mf_params *p);

/** Result of tm_mf_lateral: the forces and every intermediate of [P] §4.3.2 (docs/tyre.md). */
typedef struct tm_mf_out {
    double Fy0;     /**< pure-slip side force [N] */
    double Mz0;     /**< pure-slip self-aligning torque [N m] */
    double dfz;     /**< normalised load increment (Fz - Fz0')/Fz0' [-] */
    double alpha_y; /**< shifted slip alpha + SHy [rad] */
    double muy;     /**< lateral friction coefficient [-] */
    double By;      /**< stiffness factor [1/rad] */
    double Cy;      /**< shape factor [-] */
    double Dy;      /**< peak factor [N] */
    double Ey;      /**< curvature factor [-] (limited to <= 1) */
    double Ky;      /**< cornering stiffness dFy/dalpha at alpha_y = 0 [N/rad] */
    double SHy;     /**< horizontal shift [rad] */
    double SVy;     /**< vertical shift [N] */
    double t;       /**< pneumatic trail t(alpha_t) [m] */
    double Mzr;     /**< residual torque Mzr(alpha_r) [N m] */
    double alpha_t; /**< alpha + SHt [rad] */
    double alpha_r; /**< alpha + SHf [rad] */
    double Bt, Ct, Dt, Et; /**< trail factors [1/rad], [-], [m], [-] */
    double SHt;     /**< trail horizontal shift [rad] */
    double SHf;     /**< residual-torque shift SHy + SVy/Ky [rad] */
    double Br;      /**< residual-torque stiffness factor [1/rad] */
    double Dr;      /**< residual-torque peak [N m] */
} tm_mf_out;

/**
 * Pure lateral slip by MF 5.2: Fz wheel load [N] (<= 0: tyre off the ground, every output
 * 0), alpha slip angle [rad], gamma camber [rad]. TM_EINVAL for NULL pointers, non-finite
 * inputs or parameters that make the formula undefined (Fz0' <= 0, PKY2 = 0, LMUY = 0).
 */
tm_status tm_mf_lateral(const tm_mf_params *p, double Fz, double alpha, double gamma,
                        tm_mf_out *out);

/* ---------------------------------------------------------------- .tir property files */

/** A parsed .tir property file: the parameters and where each came from. */
typedef struct tm_tir tm_tir;

/** An empty .tir object holding tm_mf_params_default() (for building one in code). */
tm_status tm_tir_create(tm_tir **tir);
void tm_tir_free(tm_tir *tir);

/**
 * Read a .tir file: `$` and `!` start comments; `[SECTION]` headers; `KEY = value` with an
 * optional trailing comment, value a number or a quoted string; keys and section names are
 * case-insensitive. Sections outside the standard TNO set are rejected, unknown keys in
 * standard sections are ignored, [SHAPE] tables are skipped, [UNITS] must be SI. On failure
 * *tir is NULL and err (optional) names file, line, key and what was expected: TM_EIO when
 * the file cannot be read, TM_EFORMAT for everything else.
 */
tm_status tm_tir_read(const char *path, tm_tir **tir, tm_error *err);

/** The same reader on text in memory; name is used in messages (NULL: "<string>"). */
tm_status tm_tir_parse_string(const char *text, const char *name, tm_tir **tir,
                              tm_error *err);

/** The parameters (valid as long as tir lives). */
const tm_mf_params *tm_tir_params(const tm_tir *tir);
/** Copy of the parameters into *p (e.g. to scale them); TM_EINVAL on NULL. */
tm_status tm_tir_get_params(const tm_tir *tir, tm_mf_params *p);
/** Replace the parameters (no validation beyond NULL checks). */
tm_status tm_tir_set_params(tm_tir *tir, const tm_mf_params *p);
/** The file name given to the reader ("" for tm_tir_create). */
const char *tm_tir_name(const tm_tir *tir);
/** Line (1-based) on which a key (any case) was read, or 0 when it took its default. */
int tm_tir_line_of(const tm_tir *tir, const char *key);

#ifdef __cplusplus
}
#endif

#endif /* TERRAMC_TYRE_H */
