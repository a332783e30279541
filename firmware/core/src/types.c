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
