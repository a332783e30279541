/**
 * @file params.h
 * @brief The parameter table: every field of lloc_config_t with a stable numeric id, a name, a
 *        type, a unit, a range and its default. The one place that knows parameter names and ids;
 *        the hostlink, the CAN get/set frames, the host tool and the config store all go through it.
 *
 * Ids are u16, stable forever and never reused (a removed parameter's id stays retired, so an old
 * flash image or an old host tool can never set the wrong field). Ranges per module:
 *
 *   0x0000          invalid (never assigned)
 *   0x0001..0x00FF  top level (lloc_config_t itself: ts_s)
 *   0x0100..0x01FF  odom      0x0200..0x02FF  ekf
 *   0x0300..0x03FF  lines     0x0400..0x04FF  match     0x0500..0x05FF  map
 *   0x0600..0x06FF  localizer 0x0700..0x07FF  application (app.*, lrf.*; docs/app.md)
 *   0x0800..0x08FF  integ (integrity monitor)           0x0900..0x09FF  reloc (global localization)
 *   0x0A00..0x0EFF  reserved for further modules
 *   0x0F00..0x0FFF  drivers (LRF, CAN, hostlink)        0x1000..0xFFFF  reserved
 *
 * Values travel as a tagged union (lloc_param_value_t) so no double is needed in the float build.
 * The table range is the inclusive envelope [min, max] (or (min, max] where min_excl is set) of
 * one value; rules that involve several fields or sets such as {16, 32} are checked by
 * lloc_config_validate, which every set runs on the whole candidate configuration.
 */
#ifndef LINELOC_PARAMS_H
#define LINELOC_PARAMS_H

#include "lineloc/config.h"
#include "lineloc/types.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Parameter value types (also the type byte of a stored record: never renumber). */
#define LLOC_PARAM_REAL 1u  /**< lloc_real_t: float in the firmware build, double in the host reference */
#define LLOC_PARAM_U8   2u  /**< uint8_t */
#define LLOC_PARAM_I8   3u  /**< int8_t */
#define LLOC_PARAM_U32  4u  /**< uint32_t (or a uint16_t field: lloc_param_desc_t.size 2) */

/** Upper bound on the number of parameters (sizes the bitmaps of the config store). */
#define LLOC_PARAMS_CAPACITY 256u

/** A number of any parameter type; which member is meaningful follows from the type. */
typedef union {
    lloc_real_t r;   /**< LLOC_PARAM_REAL */
    int32_t i32;     /**< LLOC_PARAM_I8 (sign-extended) */
    uint32_t u32;    /**< LLOC_PARAM_U8, LLOC_PARAM_U32 */
} lloc_param_num_t;

/** A tagged parameter value, as it is got and set. */
typedef struct {
    uint8_t type;    /**< LLOC_PARAM_* */
    lloc_param_num_t v;
} lloc_param_value_t;

/** 1: the table carries each parameter's one-line description and its unit; 0: the rows have no
 * desc and unit members (the MCU images, whose firmware never sends either: the host tools read
 * them from their own build of this table; 3.5 kB of flash for the texts and 8 B per row for the
 * two pointers). */
#ifndef LLOC_CFG_PARAMS_DESC
#define LLOC_CFG_PARAMS_DESC 1
#endif

/** One row of the parameter table (constant, lives in flash). The id, offset, type, range kind and
 * size share one 32-bit word (a row is 20 B in the MCU images instead of 24 B: 368 B of flash for
 * 92 rows); read them as the members they are, the size through lloc_params_size. */
typedef struct {
    unsigned int id : 16;        /**< stable, unique, never reused */
    unsigned int offset : 10;    /**< offsetof(lloc_config_t, field) (params.c asserts the struct < 1 KiB) */
    unsigned int type : 3;       /**< LLOC_PARAM_*: how the value travels and is stored in flash */
    unsigned int min_excl : 1;   /**< 1: the range is (min, max]; 0: [min, max] */
    unsigned int size_log2 : 2;  /**< log2 of the field's bytes (lloc_params_size): the type's, or 2 for a
                                      U32 row over a uint16_t field (its range fits 16 bits; on the wire
                                      and in flash it is a u32) */
    const char *name;       /**< "module.field", the same string lloc_config_validate reports */
    lloc_param_num_t min;
    lloc_param_num_t max;
    lloc_param_num_t def;   /**< equals what lloc_config_default writes */
#if LLOC_CFG_PARAMS_DESC
    const char *unit;       /**< SI unit ("m", "rad^2", "1" for dimensionless; not in a build
                                 without descriptions: the firmware never sends it) */
    const char *desc;       /**< one line for tools and docs (not in a build without descriptions) */
#endif
} lloc_param_desc_t;

/** Bytes of the row's field in lloc_config_t: 1, 2, 4 or 8. */
static inline size_t lloc_params_size(const lloc_param_desc_t *d) { return (size_t)1u << d->size_log2; }

/** Value constructors (the host shim and protocol decoders build values with these). */
static inline lloc_param_value_t lloc_param_real(lloc_real_t x)
{
    lloc_param_value_t v;
    v.type = LLOC_PARAM_REAL;
    v.v.r = x;
    return v;
}
static inline lloc_param_value_t lloc_param_u8(uint8_t x)
{
    lloc_param_value_t v;
    v.type = LLOC_PARAM_U8;
    v.v.u32 = x;
    return v;
}
static inline lloc_param_value_t lloc_param_i8(int8_t x)
{
    lloc_param_value_t v;
    v.type = LLOC_PARAM_I8;
    v.v.i32 = x;  /* NOLINT(bugprone-signed-char-misuse,cert-str34-c): int8_t sign-extended on purpose */
    return v;
}
static inline lloc_param_value_t lloc_param_u32(uint32_t x)
{
    lloc_param_value_t v;
    v.type = LLOC_PARAM_U32;
    v.v.u32 = x;
    return v;
}

/** Number of rows in the table. */
size_t lloc_params_count(void);

/** Row i (0 <= i < count; table order = id order), or NULL. For iterating over all parameters. */
const lloc_param_desc_t *lloc_params_at(size_t i);

/** The row with this id, or NULL. */
const lloc_param_desc_t *lloc_params_by_id(uint16_t id);

/** The row with this exact name ("odom.track_m"), or NULL (also for a NULL name). */
const lloc_param_desc_t *lloc_params_by_name(const char *name);

/** Short type name: "real", "u8", "i8", "u32" ("?" for an unknown type). */
const char *lloc_params_type_str(uint8_t type);

/**
 * Check one value against its row alone: type equal (else LLOC_ERR_ARG), finite
 * (else LLOC_ERR_NONFINITE), within the range (else LLOC_ERR_RANGE; for I8/U8 also within the
 * C type). Does not run the whole-config rules.
 */
LLOC_MUST_CHECK lloc_status_t lloc_params_check(const lloc_param_desc_t *d, const lloc_param_value_t *value);

/** Read parameter `id` of *cfg. @return LLOC_OK, LLOC_ERR_ARG (NULL), LLOC_ERR_NOT_FOUND. */
LLOC_MUST_CHECK lloc_status_t lloc_params_get(const lloc_config_t *cfg, uint16_t id, lloc_param_value_t *value);

/**
 * Set parameter `id` of the active configuration *cfg: the value is checked alone
 * (lloc_params_check), then the whole candidate configuration is validated and applied
 * (lloc_config_apply). On any refusal *cfg is unchanged (bit for bit).
 * @return LLOC_OK; LLOC_ERR_NOT_FOUND (unknown id); LLOC_ERR_ARG (NULL, or the value's type is
 *         not the parameter's); LLOC_ERR_NONFINITE (NaN/Inf); LLOC_ERR_RANGE (outside the row's
 *         range, or a whole-config rule failed). *bad_field (if non-NULL) names the refused
 *         field on LLOC_ERR_NONFINITE/LLOC_ERR_RANGE, else NULL.
 */
LLOC_MUST_CHECK lloc_status_t lloc_params_set(lloc_config_t *cfg, uint16_t id, const lloc_param_value_t *value,
                                              const char **bad_field);

/** Write one value into *cfg without any check (the config store decodes into a candidate with it). */
void lloc_params_poke(lloc_config_t *cfg, const lloc_param_desc_t *d, const lloc_param_value_t *value);

/**
 * True when a change of this parameter takes effect at the next start (lloc_app_start) rather
 * than at the next cycle: the odometry's geometry and counter width, the gate and the initial
 * covariance, the map source, the unknown start, the start pose and the LRF baud (docs/app.md).
 * The one list.
 */
bool lloc_params_needs_restart(const lloc_param_desc_t *d);

/** Copy the value of row d from *src into *dst (no check). */
void lloc_params_copy(lloc_config_t *dst, const lloc_config_t *src, const lloc_param_desc_t *d);

/** True when *a and *b hold the same value in row d (reals compared with ==). */
bool lloc_params_same(const lloc_config_t *a, const lloc_config_t *b, const lloc_param_desc_t *d);

/** Every parameter back to its default: the table's `def` of each row, so the same values as
 * lloc_config_default (test_params: every field, byte for byte); padding bytes become 0. */
void lloc_params_reset(lloc_config_t *cfg);

#ifdef __cplusplus
}
#endif

#endif /* LINELOC_PARAMS_H */
