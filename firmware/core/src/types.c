/* Status names for logs and telemetry; the shared checks of covariances and segments. */
#include "lineloc/types.h"

const char *lloc_status_str(lloc_status_t st)
{
    switch (st) {
    case LLOC_OK: return "OK";
    case LLOC_NEED_MORE: return "NEED_MORE";
    case LLOC_FRAME_READY: return "FRAME_READY";
    case LLOC_ERR_ARG: return "ERR_ARG";
    case LLOC_ERR_RANGE: return "ERR_RANGE";
    case LLOC_ERR_NONFINITE: return "ERR_NONFINITE";
    case LLOC_ERR_FULL: return "ERR_FULL";
    case LLOC_ERR_NOT_PD: return "ERR_NOT_PD";
    case LLOC_ERR_GATE: return "ERR_GATE";
    case LLOC_ERR_JUMP: return "ERR_JUMP";
    case LLOC_ERR_CRC: return "ERR_CRC";
    case LLOC_ERR_FORMAT: return "ERR_FORMAT";
    case LLOC_ERR_TIMEOUT: return "ERR_TIMEOUT";
    case LLOC_ERR_STATE: return "ERR_STATE";
    case LLOC_ERR_NOT_FOUND: return "ERR_NOT_FOUND";
    case LLOC_ERR_DEGENERATE: return "ERR_DEGENERATE";
    case LLOC_ERR_IO: return "ERR_IO";
    case LLOC_ERR_OVERFLOW: return "ERR_OVERFLOW";
    default: return "UNKNOWN";
    }
}

bool lloc_cov2_finite(const lloc_cov2_t *c)
{
    return lloc_isfinite(c->aa) && lloc_isfinite(c->ab) && lloc_isfinite(c->bb);
}

bool lloc_cov2_is_psd(const lloc_cov2_t *c)
{
    if (!lloc_cov2_finite(c) || !(c->aa >= LLOC_R(0.0)) || !(c->bb >= LLOC_R(0.0))) {
        return false;
    }
    return c->aa * c->bb - c->ab * c->ab >= -LLOC_COV2_PSD_TOL_REL * c->aa * c->bb;
}

bool lloc_segment_finite(const lloc_segment_t *s)
{
    return lloc_isfinite(s->p1.x_m) && lloc_isfinite(s->p1.y_m) && lloc_isfinite(s->p2.x_m) &&
           lloc_isfinite(s->p2.y_m) && lloc_isfinite(s->line.angle_rad) && lloc_isfinite(s->line.dist_m) &&
           lloc_cov2_finite(&s->line.cov);
}

/* ---- sin, cos (types.h) ---------------------------------------------------------------------- */

/* r = x - k pi/2 for the nearest k, pi/2 in three parts (the first 8 bits: k * it is exact for
 * |k| < 2^16); *q = k mod 4. */
static float prv_reduce(float x, unsigned *q)
{
    if (fabsf(x) > 1e5f) {
        x -= 6.28318530717958647692f * floorf(x * 0.15915494309189533577f + 0.5f);  /* a coarse first turn */
    }
    const float k = floorf(x * 0.63661977236758134308f + 0.5f);
    *q = (unsigned)((int32_t)k & 3);
    return ((x - k * 1.5703125f) - k * 4.8375129699707031e-4f) - k * 7.5497899548918821e-8f;
}

static float prv_sin_poly(float r)
{
    const float z = r * r;
    return r + r * z * ((-1.9515295891e-4f * z + 8.3321608736e-3f) * z - 1.6666654611e-1f);
}

static float prv_cos_poly(float r)
{
    const float z = r * r;
    return 1.0f - 0.5f * z + z * z * ((2.443315711809948e-5f * z - 1.388731625493765e-3f) * z + 4.166664568298827e-2f);
}

float lloc_sinf(float x)
{
    if (!isfinite(x)) {
        return x - x;  /* NaN */
    }
    unsigned q = 0u;
    const float r = prv_reduce(x, &q);
    switch (q) {
    case 0u: return prv_sin_poly(r);
    case 1u: return prv_cos_poly(r);
    case 2u: return -prv_sin_poly(r);
    default: return -prv_cos_poly(r);
    }
}

float lloc_cosf(float x)
{
    if (!isfinite(x)) {
        return x - x;
    }
    unsigned q = 0u;
    const float r = prv_reduce(x, &q);
    switch (q) {
    case 0u: return prv_cos_poly(r);
    case 1u: return -prv_sin_poly(r);
    case 2u: return -prv_cos_poly(r);
    default: return prv_sin_poly(r);
    }
}
