/**
 * @file types.h
 * @brief Types shared by every lineloc module: status codes, the numeric type, angles, poses,
 *        lines in normal form and small symmetric covariances.
 *
 * Numeric builds (chosen at compile time):
 *   - default: `lloc_real_t` is `float` (Cortex-M4F single-precision FPU);
 *   - `LLOC_CFG_REAL_DOUBLE`: `lloc_real_t` is `double` (host reference build).
 * Literals go through LLOC_R() so a float build never promotes to double by accident
 * (`-Wdouble-promotion -Wfloat-conversion` are part of the strict build).
 */
#ifndef LINELOC_TYPES_H
#define LINELOC_TYPES_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <math.h>

#ifdef __cplusplus
extern "C" {
#endif

/* ------------------------------------------------------------------------------------------ */
/* Status                                                                                      */
/* ------------------------------------------------------------------------------------------ */

/** One status type for the whole project: 0 = OK, > 0 progress of a streaming parser, < 0 error. */
typedef int32_t lloc_status_t;

#define LLOC_OK               0   /**< done */
#define LLOC_NEED_MORE        1   /**< streaming parser: feed more bytes */
#define LLOC_FRAME_READY      2   /**< streaming parser: a complete, checked frame is available */

#define LLOC_ERR_ARG        (-1)  /**< NULL pointer or argument outside its documented domain */
#define LLOC_ERR_RANGE      (-2)  /**< configuration value out of range */
#define LLOC_ERR_NONFINITE  (-3)  /**< NaN or Inf in an input */
#define LLOC_ERR_FULL       (-4)  /**< fixed-capacity container is full (nothing overwritten) */
#define LLOC_ERR_NOT_PD     (-5)  /**< innovation covariance not positive definite */
#define LLOC_ERR_GATE       (-6)  /**< measurement rejected by the chi-square (NIS) gate */
#define LLOC_ERR_JUMP       (-7)  /**< encoder step faster than the configured maximum wheel speed */
#define LLOC_ERR_CRC        (-8)  /**< checksum mismatch */
#define LLOC_ERR_FORMAT     (-9)  /**< malformed frame / telegram */
#define LLOC_ERR_TIMEOUT    (-10) /**< no answer in time */
#define LLOC_ERR_STATE      (-11) /**< call not allowed in the current state */
#define LLOC_ERR_NOT_FOUND  (-12) /**< unknown id / no such element */
#define LLOC_ERR_DEGENERATE (-13) /**< geometry without a unique answer (e.g. all points equal) */
#define LLOC_ERR_IO         (-14) /**< the lower layer (HAL, flash, device) failed */
#define LLOC_ERR_OVERFLOW   (-15) /**< a fixed-point result did not fit its type: saturated and counted (fixed.h) */

/** A short, constant, human-readable name for a status ("OK", "ERR_GATE", ...). Never NULL. */
const char *lloc_status_str(lloc_status_t st);

#if defined(__GNUC__)
#define LLOC_MUST_CHECK __attribute__((warn_unused_result))
#else
#define LLOC_MUST_CHECK
#endif

/* ------------------------------------------------------------------------------------------ */
/* Numeric type                                                                                */
/* ------------------------------------------------------------------------------------------ */

/**
 * sin and cos in float for the angles the core computes (|x| up to 1e5 rad: reduced by pi/2 in
 * three parts, Cody & Waite, then the single-precision minimax polynomials of Moshier's Cephes on
 * [-pi/4, pi/4]; within 2 ulp of the exact value, tests/unit/test_trig.c). Beyond 1e5 rad the
 * reduction loses digits (never an angle of ours). NaN and Inf give NaN. A target whose libm
 * sinf/cosf carry a large-argument reduction it never needs (newlib: about 4 kB on a Cortex-M3)
 * sets LLOC_CFG_OWN_TRIG 1 and the core calls these instead.
 */
#ifndef LLOC_CFG_OWN_TRIG
#define LLOC_CFG_OWN_TRIG 0
#endif
float lloc_sinf(float x);
float lloc_cosf(float x);

#if defined(LLOC_CFG_REAL_DOUBLE)
typedef double lloc_real_t;
#define LLOC_SQRT  sqrt
#define LLOC_SIN   sin
#define LLOC_COS   cos
#define LLOC_ATAN2 atan2
#define LLOC_FABS  fabs
#define LLOC_FLOOR floor
#define LLOC_LOG   log
#define LLOC_EXP   exp
#define LLOC_EPS   2.220446049250313e-16
#else
typedef float lloc_real_t;
#define LLOC_SQRT  sqrtf
#if LLOC_CFG_OWN_TRIG
#define LLOC_SIN   lloc_sinf
#define LLOC_COS   lloc_cosf
#else
#define LLOC_SIN   sinf
#define LLOC_COS   cosf
#endif
#define LLOC_ATAN2 atan2f
#define LLOC_FABS  fabsf
#define LLOC_FLOOR floorf
#define LLOC_LOG   logf
#define LLOC_EXP   expf
#define LLOC_EPS   1.1920929e-07f
#endif


/** A literal in the build's numeric type (explicit cast: no silent double promotion). */
#define LLOC_R(x) ((lloc_real_t)(x))

#define LLOC_PI     LLOC_R(3.14159265358979323846)
#define LLOC_TWO_PI LLOC_R(6.28318530717958647692)

/** True when x is neither NaN nor +-Inf. */
static inline bool lloc_isfinite(lloc_real_t x) { return isfinite(x) != 0; }

/** True when -lim <= x <= lim; false for NaN (the range checks of the configuration). */
static inline bool lloc_in_abs(lloc_real_t x, lloc_real_t lim) { return x >= -lim && x <= lim; }

/** Wrap an angle to (-pi, pi]. Non-finite input is returned unchanged. Exact enough for every angle
 * the core computes; beyond about 2e9 rad (float) one turn is below the input's
 * resolution and the result may lie outside (-pi, pi]: a caller taking angles from outside checks
 * the result (lloc_can_pose_encode does; found by tools/fuzz/fuzz_can). */
static inline lloc_real_t lloc_wrap_pi(lloc_real_t a)
{
    if (!lloc_isfinite(a)) {
        return a;
    }
    if (a > LLOC_PI || a <= -LLOC_PI) {
        a -= LLOC_TWO_PI * LLOC_FLOOR((a + LLOC_PI) / LLOC_TWO_PI);  /* now in [-pi, pi) */
        if (a <= -LLOC_PI) {
            a += LLOC_TWO_PI;
        }
        if (a > LLOC_PI) {  /* rounding at the upper edge */
            a -= LLOC_TWO_PI;
        }
    }
    return a;
}

/* ------------------------------------------------------------------------------------------ */
/* Geometry                                                                                    */
/* ------------------------------------------------------------------------------------------ */

/** Robot pose in the world frame; theta is CCW-positive from the world x axis (REP 103). */
typedef struct {
    lloc_real_t x_m;
    lloc_real_t y_m;
    lloc_real_t theta_rad;
} lloc_pose_t;

/** Symmetric 2x2 covariance [[aa, ab], [ab, bb]] of a pair (a, b), in the pair's units squared. */
typedef struct {
    lloc_real_t aa;
    lloc_real_t ab;
    lloc_real_t bb;
} lloc_cov2_t;

/**
 * An infinite line in normal form: the set of points p with p . (cos a, sin a) = d, d >= 0 for a
 * canonical line. In the world frame this is the paper's (beta, rho) of eq. 8 (we call it
 * (alpha, r)); in the robot frame the paper's (psi, r) of eq. 9 (we call it (psi, rho)).
 * cov is the covariance of (angle_rad, dist_m): aa in rad^2, ab in rad*m, bb in m^2.
 */
typedef struct {
    lloc_real_t angle_rad;
    lloc_real_t dist_m;
    lloc_cov2_t cov;
} lloc_nline_t;


/**
 * The one positive semi-definiteness test for 2x2 covariances (map lines, measured lines, the
 * measurement noise of an update): finite, aa >= 0, bb >= 0 and det >= -LLOC_COV2_PSD_TOL_REL * aa * bb.
 * The tolerance admits a rank-1 covariance carried through a rotation in float (its determinant
 * comes out a few ulps below zero); every module uses this one function, so what the map accepts
 * an update accepts too.
 */
#define LLOC_COV2_PSD_TOL_REL LLOC_R(1e-5)
bool lloc_cov2_is_psd(const lloc_cov2_t *c);

/** True when all three entries are finite. */
bool lloc_cov2_finite(const lloc_cov2_t *c);

/** A point in a plane frame (say which in the variable name: _robot, _world). */
typedef struct {
    lloc_real_t x_m;
    lloc_real_t y_m;
} lloc_point_t;

/**
 * A line segment: its two end points (in scan order: p1 from the lower beam index), the
 * infinite line it lies on in normal form with the (angle, dist) covariance, and where it came
 * from in the scan. Used for extracted segments (robot frame) and map segments (world frame).
 */
typedef struct {
    lloc_point_t p1;
    lloc_point_t p2;
    lloc_nline_t line;
    uint16_t n_points;      /**< points the fit used (0 for a map segment given by hand) */
    uint16_t first_beam;    /**< beam index of p1 (map segments: 0) */
    uint16_t last_beam;     /**< beam index of p2 */
    lloc_real_t threshold_m;/**< the distance threshold the extractor used for this segment */
    lloc_real_t dbias[2];   /**< d(angle, dist)/db for a range offset b common to every beam of the
                                 fit: [0] in rad/m, [1] in m/m (lines.h, "Correlated range error");
                                 zero for a map segment given by hand */
} lloc_segment_t;

/** The one "segment is finite" check (end points, line, covariance): map, matcher and localizer. */
bool lloc_segment_finite(const lloc_segment_t *s);

/* ------------------------------------------------------------------------------------------ */
/* Laser scans: the interface between any LRF driver and the line extractor                    */
/* ------------------------------------------------------------------------------------------ */

#ifndef LLOC_CFG_MAX_BEAMS
#define LLOC_CFG_MAX_BEAMS 722u  /**< 181, 361, 401, 660, 682, 721 beams all fit */
#endif

/** Why a beam has no usable range (per-beam validity). */
#define LLOC_BEAM_OK          0u  /**< a valid range */
#define LLOC_BEAM_NO_RETURN   1u  /**< nothing within the maximum range */
#define LLOC_BEAM_DAZZLE      2u  /**< SICK 0x1FFx-type error code: dazzled / measurement error */
#define LLOC_BEAM_TOO_NEAR    3u  /**< below the configured minimum range */
#define LLOC_BEAM_OUT_OF_RANGE 4u /**< above the configured maximum range */
#define LLOC_BEAM_ERROR       5u  /**< any other error code from the device */

/**
 * One polar scan, beams counter-clockwise from start_angle_rad (robot frame, 0 = straight ahead,
 * REP 103): beam i is at start_angle_rad + i * increment_rad. SICK LMS 2xx: 361 beams from
 * -pi/2 in 0.5 degree steps.
 */
typedef struct {
    uint32_t t_us;                          /**< time of the scan (middle), microseconds */
    uint16_t n_beams;                       /**< <= LLOC_CFG_MAX_BEAMS */
    lloc_real_t start_angle_rad;
    lloc_real_t increment_rad;
    uint16_t range_mm[LLOC_CFG_MAX_BEAMS];  /**< valid only where status is LLOC_BEAM_OK */
    uint8_t status[LLOC_CFG_MAX_BEAMS];     /**< LLOC_BEAM_* */
} lloc_scan_t;

#ifdef __cplusplus
}
#endif

#endif /* LINELOC_TYPES_H */
