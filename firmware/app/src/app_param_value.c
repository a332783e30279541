/* Parameter values to and from the two wires: the hostlink's typed value (f32 or i32) and CAN's
 * float32 (docs/app.md, "Parameters"). Pure conversions, no state: the lowest layer of the app
 * (app_priv.h), used by the parameter answers (app_hl_tx.c) and both links' requests. */
#include <string.h>

#include "app_priv.h"
#include "lineloc/f32i.h"

void lloc_app_param_to_hl(const lloc_param_value_t *v, lloc_hl_value_t *out)
{
    memset(out, 0, sizeof *out);
    switch (v->type) {
    case LLOC_PARAM_REAL:
        out->vtype = LLOC_HL_VT_F32;
        out->f32 = (float)v->v.r;
        break;
    case LLOC_PARAM_I8:
        out->vtype = LLOC_HL_VT_I32;
        out->i32 = v->v.i32;
        break;
    case LLOC_PARAM_U8:
    case LLOC_PARAM_U32:
        out->vtype = LLOC_HL_VT_I32;
        /* every u32 row's maximum is far below 2^31 (params.c); saturate anyway */
        out->i32 = v->v.u32 > (uint32_t)INT32_MAX ? INT32_MAX : (int32_t)v->v.u32;
        break;
    default:
        out->vtype = LLOC_HL_VT_NONE;
        break;
    }
}

lloc_real_t lloc_app_param_to_real(const lloc_param_value_t *v)
{
    switch (v->type) {
    case LLOC_PARAM_REAL: return v->v.r;
    case LLOC_PARAM_I8: return lloc_rop_from_i64(v->v.i32);
    case LLOC_PARAM_U8:
    case LLOC_PARAM_U32: return lloc_rop_from_i64((int64_t)v->v.u32);
    default: return LLOC_R(0.0);
    }
}

/* An integer for row d from a signed 64-bit candidate. */
static lloc_status_t prv_int_value(const lloc_param_desc_t *d, int64_t x, lloc_param_value_t *out)
{
    out->type = d->type;
    if (d->type == LLOC_PARAM_I8) {
        if (x < INT32_MIN || x > INT32_MAX) {
            return LLOC_ERR_RANGE;
        }
        out->v.i32 = (int32_t)x;  /* lloc_params_check refuses what is outside int8 */
        return LLOC_OK;
    }
    if (x < 0 || x > (int64_t)UINT32_MAX) {
        return LLOC_ERR_RANGE;
    }
    out->v.u32 = (uint32_t)x;
    return LLOC_OK;
}

lloc_status_t lloc_app_param_from_hl(const lloc_param_desc_t *d, const lloc_hl_value_t *in, lloc_param_value_t *out)
{
    if (d->type == LLOC_PARAM_REAL) {
        if (in->vtype != LLOC_HL_VT_F32) {
            return LLOC_ERR_ARG;
        }
        const lloc_real_t x = (lloc_real_t)in->f32;
        if (!lloc_rop_finite(x)) {
            return LLOC_ERR_NONFINITE;
        }
        *out = lloc_param_real(x);
        return LLOC_OK;
    }
    if (in->vtype != LLOC_HL_VT_I32) {
        return LLOC_ERR_ARG;
    }
    return prv_int_value(d, (int64_t)in->i32, out);
}

lloc_status_t lloc_app_param_from_real(const lloc_param_desc_t *d, lloc_real_t x, lloc_param_value_t *out)
{
    if (!lloc_rop_finite(x)) {
        return LLOC_ERR_NONFINITE;
    }
    if (d->type == LLOC_PARAM_REAL) {
        *out = lloc_param_real(x);
        return LLOC_OK;
    }
    /* integers travel as float32 on CAN (exact to 2^24): refuse a fraction, then the range */
    if (!lloc_rop_eq(lloc_rop_floor(x), x)) {
        return LLOC_ERR_FORMAT;
    }
    if (lloc_rop_lt(x, LLOC_R(-2147483648.0)) || lloc_rop_lt(LLOC_R(4294967040.0), x)) {
        return LLOC_ERR_RANGE;
    }
    /* through int32 / uint32 (lloc_rop_to_i64), not (int64_t)x: libgcc converts a float to 64
     * bits in soft double (__aeabi_f2lz), which was the last double in the CAN path (issue 16) */
    return prv_int_value(d, lloc_rop_to_i64(x), out);
}
