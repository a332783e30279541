/* Parameter table: complete (every lloc_config_t field, checked against a list kept here), ids
 * unique and in their module's range, defaults equal lloc_config_default, ranges agree with
 * lloc_config_validate at both edges, refused sets leave the active config bit-identical, and
 * docs/config.md carries the table as generated from the C table.
 *
 * `test_params --doc-table` prints the markdown table for docs/config.md. */
#include "test_util.h"

#include <float.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "lineloc/params.h"

/* Every field of lloc_config_t, maintained by hand: a field added to the struct must be added
 * here and to the table, or test_table_covers_every_field fails. */
typedef struct {
    const char *name;
    size_t offset;
    size_t size;
} prv_field_t;
#define F(path) {#path, offsetof(lloc_config_t, path), sizeof(((lloc_config_t *)0)->path)}
/* a field whose parameter name is not its C path (the lrf.* rows live in lloc_app_cfg_t) */
#define FN(path, pname) {pname, offsetof(lloc_config_t, path), sizeof(((lloc_config_t *)0)->path)}
static const prv_field_t prv_fields[] = {
    F(ts_s),
    F(odom.wheel_diameter_m), F(odom.track_m), F(odom.ticks_per_rev), F(odom.counter_bits),
    F(odom.left_sign), F(odom.right_sign), F(odom.max_wheel_speed_m_s), F(odom.wheel_ratio),
    F(ekf.predict_mode), F(ekf.input_noise_delta), F(ekf.q_floor_xy_m2_s), F(ekf.q_floor_theta_rad2_s),
    F(ekf.heading_var_rad2), F(ekf.gate_prob), F(ekf.init_sigma_xy_m), F(ekf.init_sigma_theta_rad),
    F(ekf.odo_model), F(ekf.wheel_var_m2_per_m), F(ekf.turn_var_rad2_per_rad), F(ekf.wheel_scale_sigma),
    F(ekf.track_sigma), F(ekf.map_model), F(ekf.lrf_bias_sigma_m),
    F(lines.algorithm), F(lines.fit), F(lines.dynamic_threshold), F(lines.refine_ends), F(lines.n1),
    F(lines.min_points), F(lines.max_skip), F(lines.n2_frac), F(lines.min_range_m), F(lines.max_range_m),
    F(lines.dist_thresh_m), F(lines.dist_thresh_max_m), F(lines.dyn_scale), F(lines.dist_thresh_min_m),
    F(lines.max_gap_m), F(lines.sigma_r0_m), F(lines.sigma_r1), F(lines.sigma_phi_rad),
    F(lines.deskew), F(lines.n_sweeps), F(lines.sweep_s), F(lines.fov_share), F(lines.sigma_bias_m), F(lines.sigma_tilt_m),
    F(lines.min_length_m),
    F(match.overlap_t_m), F(match.t_rho_m2), F(match.t_psi_rad2), F(match.use_mahalanobis),
    F(match.mahal_prob), F(match.ambiguity_ratio), F(match.overlap_sigmas), F(match.overlap_margin_m),
    F(loc.mode), F(loc.map_source), F(loc.latency_comp), F(loc.max_scan_age_us), F(loc.max_heading_age_us),
    F(loc.lrf_x_m), F(loc.lrf_y_m), F(loc.lrf_yaw_rad), F(loc.start_unknown), F(loc.reloc_auto),
    F(integ.lost_after_ms), F(integ.degraded_after_ms), F(integ.good_after_scans), F(integ.min_wall_segments),
    F(integ.min_wall_length_m), F(integ.min_explained_share), F(integ.nis_mean_max), F(integ.nis_cap),
    F(integ.heading_reject_count), F(integ.max_sigma_xy_m), F(integ.max_sigma_theta_rad), F(integ.lost_sigma_xy_m),
    F(integ.good_share), F(integ.free_space), F(integ.through_margin_m), F(integ.agree_angle_rad),
    F(integ.blind_after_ms),
    F(reloc.min_pair_angle_rad), F(reloc.angle_tol_rad), F(reloc.length_slack_m), F(reloc.min_seg_length_m),
    F(reloc.heading_gate_sigmas), F(reloc.match_psi_rad), F(reloc.match_rho_m), F(reloc.through_margin_m),
    F(reloc.beam_stride), F(reloc.budget_ops), F(reloc.verify_cycles), F(reloc.min_match_share),
    F(reloc.max_through_share), F(reloc.accept_margin), F(reloc.accept_min_score), F(reloc.init_sigma_xy_m), F(reloc.init_sigma_theta_rad),
    F(app.cycle_us), F(app.x0_m), F(app.y0_m), F(app.theta0_rad), F(app.telemetry), F(app.can_pose_period),
    FN(app.lrf_baud, "lrf.baud"), FN(app.lrf_latency_us, "lrf.latency_us"),
};
#undef F
#undef FN
#define N_FIELDS (sizeof prv_fields / sizeof prv_fields[0])

static size_t prv_type_size(uint8_t t)
{
    return t == LLOC_PARAM_REAL ? sizeof(lloc_real_t) : t == LLOC_PARAM_U32 ? 4u : 1u;
}

/* The bytes a row covers in lloc_config_t: its type's, except a U32 row over a uint16_t field. */
static size_t prv_row_size(const lloc_param_desc_t *d)
{
    if (d->type == LLOC_PARAM_U32 && lloc_params_size(d) == 2u) {
        assert_true(d->max.u32 <= UINT16_MAX);  /* the range keeps every value within the field */
        return 2u;
    }
    assert_int_equal(lloc_params_size(d), prv_type_size(d->type));
    return lloc_params_size(d);
}

/* A config with every byte (padding included) set, so memcmp is meaningful. */
static void prv_defaults(lloc_config_t *c)
{
    memset(c, 0xA5, sizeof *c);
    lloc_config_default(c);
}

static void test_table_covers_every_field(void **state)
{
    (void)state;
    assert_int_equal(lloc_params_count(), N_FIELDS);
    for (size_t f = 0; f < N_FIELDS; ++f) {
        const lloc_param_desc_t *d = lloc_params_by_name(prv_fields[f].name);
        if (d == NULL) {
            fail_msg("field %s has no parameter", prv_fields[f].name);
        }
        assert_int_equal(d->offset, prv_fields[f].offset);
        assert_int_equal(prv_row_size(d), prv_fields[f].size);
    }
    /* and no two rows alias the same bytes, nor reach past the struct */
    for (size_t i = 0; i < lloc_params_count(); ++i) {
        const lloc_param_desc_t *a = lloc_params_at(i);
        assert_true(a->offset + prv_row_size(a) <= sizeof(lloc_config_t));
        for (size_t j = i + 1; j < lloc_params_count(); ++j) {
            const lloc_param_desc_t *b = lloc_params_at(j);
            assert_true(a->offset + prv_row_size(a) <= b->offset || b->offset + prv_row_size(b) <= a->offset);
        }
    }
    assert_null(lloc_params_at(lloc_params_count()));
}

static void test_ids_unique_and_in_module_range(void **state)
{
    (void)state;
    for (size_t i = 0; i < lloc_params_count(); ++i) {
        const lloc_param_desc_t *a = lloc_params_at(i);
        assert_int_not_equal(a->id, 0);
        assert_ptr_equal(lloc_params_by_id(a->id), a);
        assert_ptr_equal(lloc_params_by_name(a->name), a);
        if (i > 0) {
            assert_true(lloc_params_at(i - 1)->id < a->id);  /* sorted, hence unique */
        }
        /* module prefix -> id block (params.h) */
        unsigned block = 0x00u;
        if (strncmp(a->name, "odom.", 5) == 0) {
            block = 0x01u;
        } else if (strncmp(a->name, "ekf.", 4) == 0) {
            block = 0x02u;
        } else if (strncmp(a->name, "lines.", 6) == 0) {
            block = 0x03u;
        } else if (strncmp(a->name, "match.", 6) == 0) {
            block = 0x04u;
        } else if (strncmp(a->name, "loc.", 4) == 0) {
            block = 0x06u;
        } else if (strncmp(a->name, "app.", 4) == 0 || strncmp(a->name, "lrf.", 4) == 0) {
            block = 0x07u;  /* the firmware application (docs/app.md) */
        } else if (strncmp(a->name, "integ.", 6) == 0) {
            block = 0x08u;
        } else if (strncmp(a->name, "reloc.", 6) == 0) {
            block = 0x09u;
        } else {
            assert_null(strchr(a->name, '.'));
        }
        assert_int_equal(a->id >> 8, block);
        assert_non_null(a->unit);
        assert_true(strlen(a->unit) > 0);
        assert_non_null(a->desc);
        assert_string_not_equal(lloc_params_type_str(a->type), "?");
    }
    assert_null(lloc_params_by_id(0));
    assert_null(lloc_params_by_id(0xFFFF));
    assert_null(lloc_params_by_name("odom.track"));
    assert_null(lloc_params_by_name(NULL));
}

static void test_defaults_equal_config_default(void **state)
{
    (void)state;
    lloc_config_t c;
    prv_defaults(&c);
    for (size_t i = 0; i < lloc_params_count(); ++i) {
        const lloc_param_desc_t *d = lloc_params_at(i);
        lloc_param_value_t v;
        assert_int_equal(lloc_params_get(&c, d->id, &v), LLOC_OK);
        assert_int_equal(v.type, d->type);
        switch (d->type) {
        case LLOC_PARAM_REAL: assert_memory_equal(&v.v.r, &d->def.r, sizeof v.v.r); break;
        case LLOC_PARAM_I8: assert_int_equal(v.v.i32, d->def.i32); break;
        default: assert_int_equal(v.v.u32, d->def.u32); break;
        }
        /* the default lies inside its own range */
        assert_int_equal(lloc_params_check(d, &v), LLOC_OK);
    }
    /* spot-check the paper's values through the name API */
    lloc_param_value_t v;
    assert_int_equal(lloc_params_get(&c, lloc_params_by_name("odom.track_m")->id, &v), LLOC_OK);
    assert_near(v.v.r, 0.60, 1e-7);
    assert_int_equal(lloc_params_get(&c, lloc_params_by_name("ekf.heading_var_rad2")->id, &v), LLOC_OK);
    assert_near(v.v.r, 0.0265, 1e-9);
}

/* lloc_params_reset writes the defaults from the table's rows (the app and the store reset through
 * it): every field equal, byte for byte, to what lloc_config_default writes, from any prior content,
 * and the padding (the bytes no row covers) zero. */
static void test_reset_equals_config_default(void **state)
{
    (void)state;
    lloc_config_t ref;
    prv_defaults(&ref);
    static const unsigned char fills[] = {0x00u, 0xA5u, 0xFFu};
    for (size_t k = 0; k < sizeof fills; ++k) {
        lloc_config_t c;
        memset(&c, fills[k], sizeof c);
        lloc_params_reset(&c);
        unsigned char covered[sizeof(lloc_config_t)];
        memset(covered, 0, sizeof covered);
        for (size_t i = 0; i < lloc_params_count(); ++i) {
            const lloc_param_desc_t *d = lloc_params_at(i);
            assert_memory_equal((const uint8_t *)&c + d->offset, (const uint8_t *)&ref + d->offset, prv_row_size(d));
            memset(covered + d->offset, 1, prv_row_size(d));
        }
        for (size_t b = 0; b < sizeof c; ++b) {
            if (covered[b] == 0u) {
                assert_int_equal(((const unsigned char *)&c)[b], 0);
            }
        }
        assert_int_equal(lloc_config_validate(&c, NULL), LLOC_OK);
    }
    lloc_params_reset(NULL);  /* no effect, no crash */
}

/* Value at, or just past, an edge of the range. */
static lloc_param_value_t prv_edge(const lloc_param_desc_t *d, bool upper, bool outside)
{
    lloc_param_value_t v;
    v.type = d->type;
    switch (d->type) {
    case LLOC_PARAM_REAL: {
        const lloc_real_t e = upper ? d->max.r : d->min.r;
        const lloc_real_t away = upper ? LLOC_R(INFINITY) : LLOC_R(-INFINITY);
#if defined(LLOC_CFG_REAL_DOUBLE)
        v.v.r = outside ? nextafter(e, away) : e;
#else
        v.v.r = outside ? nextafterf(e, away) : e;
#endif
        break;
    }
    case LLOC_PARAM_I8:
        v.v.i32 = (upper ? d->max.i32 : d->min.i32) + (outside ? (upper ? 1 : -1) : 0);
        break;
    default:
        v.v.u32 = (upper ? d->max.u32 : d->min.u32) + (outside ? (upper ? 1u : 0xFFFFFFFFu) : 0u);
        break;
    }
    return v;
}

/* Fields bound by a cross-field rule in lloc_config_validate (lines.c). */
static bool prv_cross_partners(const char *a, const char *b)
{
    static const char *const pairs[][2] = {
        {"lines.dist_thresh_min_m", "lines.dist_thresh_max_m"},
        {"lines.min_range_m", "lines.max_range_m"},
        {"integ.degraded_after_ms", "integ.lost_after_ms"},
        {"loc.start_unknown", "loc.map_source"},
    };
    for (size_t i = 0; i < sizeof pairs / sizeof pairs[0]; ++i) {
        if ((strcmp(a, pairs[i][0]) == 0 && strcmp(b, pairs[i][1]) == 0) ||
            (strcmp(a, pairs[i][1]) == 0 && strcmp(b, pairs[i][0]) == 0)) {
            return true;
        }
    }
    return false;
}

/* Partners of a cross-field rule set so that the whole envelope of row d is allowed: the
 * DEGRADED time up to the largest LOST time, the LOST time down to a DEGRADED time of 0, an unknown
 * start with a given map, the bad-scan share up to a good-scan share of 1 and back. */
static void prv_permissive(lloc_config_t *c, const lloc_param_desc_t *d)
{
    if (strcmp(d->name, "integ.degraded_after_ms") == 0) {
        c->integ.lost_after_ms = 60000u;
    } else if (strcmp(d->name, "integ.lost_after_ms") == 0) {
        c->integ.degraded_after_ms = 0u;
    } else if (strcmp(d->name, "loc.start_unknown") == 0) {
        c->loc.map_source = LLOC_LOC_MAP_GIVEN;
    } else if (strcmp(d->name, "integ.min_explained_share") == 0) {
        c->integ.good_share = LLOC_R(1.0);
    } else if (strcmp(d->name, "integ.good_share") == 0) {
        c->integ.min_explained_share = LLOC_R(0.0);
    }
}

/* The table's ranges agree with lloc_config_validate: inside edges are accepted by set (the
 * whole config validates, its cross-field partners permitting), values just outside are refused,
 * by the table and by validate. */
static void test_ranges_agree_with_validate(void **state)
{
    (void)state;
    for (size_t i = 0; i < lloc_params_count(); ++i) {
        const lloc_param_desc_t *d = lloc_params_at(i);
        for (int upper = 0; upper < 2; ++upper) {
            lloc_config_t c;
            prv_defaults(&c);
            prv_permissive(&c, d);
            const char *bad = NULL;
            lloc_param_value_t in = prv_edge(d, upper != 0, false);
            const bool open = !upper && d->min_excl;
            const lloc_status_t st = lloc_params_set(&c, d->id, &in, &bad);
            if (open) {
                assert_int_equal(st, LLOC_ERR_RANGE);
                lloc_param_value_t above = in;  /* the smallest value above an open edge is fine */
#if defined(LLOC_CFG_REAL_DOUBLE)
                above.v.r = nextafter(in.v.r, LLOC_R(INFINITY));
#else
                above.v.r = nextafterf(in.v.r, LLOC_R(INFINITY));
#endif
                assert_int_equal(lloc_params_set(&c, d->id, &above, &bad), LLOC_OK);
            } else if (st != LLOC_OK) {
                fail_msg("%s: inside edge refused (%s, bad %s)", d->name, lloc_status_str(st), bad ? bad : "-");
            }
            /* just outside: refused by the table, and validate agrees the field is bad */
            lloc_param_value_t out = prv_edge(d, upper != 0, true);
            prv_defaults(&c);
            assert_int_equal(lloc_params_set(&c, d->id, &out, &bad), LLOC_ERR_RANGE);
            assert_string_equal(bad, d->name);
            if (d->type == LLOC_PARAM_I8 && (out.v.i32 < INT8_MIN || out.v.i32 > INT8_MAX)) {
                continue;  /* not representable in the field: only the table can judge it */
            }
            if (d->type == LLOC_PARAM_U8 && out.v.u32 > UINT8_MAX) {
                continue;
            }
            lloc_config_t raw;
            prv_defaults(&raw);
            lloc_params_poke(&raw, d, open ? &in : &out);
            assert_int_equal(lloc_config_validate(&raw, &bad), LLOC_ERR_RANGE);
            /* A cross-field rule may name its partner: the pair is refused either way. */
            if (strcmp(bad, d->name) != 0 && !prv_cross_partners(bad, d->name)) {
                fail_msg("%s out of range, but validate names %s", d->name, bad);
            }
        }
    }
}

static void test_set_get_round_trip(void **state)
{
    (void)state;
    lloc_config_t c;
    prv_defaults(&c);
    const char *bad = "x";
    lloc_param_value_t v = lloc_param_real(LLOC_R(0.55));
    const uint16_t track = lloc_params_by_name("odom.track_m")->id;
    assert_int_equal(lloc_params_set(&c, track, &v, &bad), LLOC_OK);
    assert_null(bad);
    assert_true(c.odom.track_m == LLOC_R(0.55));
    lloc_param_value_t g;
    assert_int_equal(lloc_params_get(&c, track, &g), LLOC_OK);
    assert_int_equal(g.type, LLOC_PARAM_REAL);
    assert_true(g.v.r == LLOC_R(0.55));

    v = lloc_param_u8(16u);
    assert_int_equal(lloc_params_set(&c, lloc_params_by_name("odom.counter_bits")->id, &v, &bad), LLOC_OK);
    assert_int_equal(c.odom.counter_bits, 16);
    v = lloc_param_i8(-1);
    assert_int_equal(lloc_params_set(&c, lloc_params_by_name("odom.left_sign")->id, &v, &bad), LLOC_OK);
    assert_int_equal(c.odom.left_sign, -1);
    v = lloc_param_u32(4096u);
    assert_int_equal(lloc_params_set(&c, lloc_params_by_name("odom.ticks_per_rev")->id, &v, &bad), LLOC_OK);
    assert_int_equal(c.odom.ticks_per_rev, 4096u);
    assert_int_equal(lloc_params_get(&c, lloc_params_by_name("odom.left_sign")->id, &g), LLOC_OK);
    assert_int_equal(g.type, LLOC_PARAM_I8);
    assert_int_equal(g.v.i32, -1);

    /* a U32 row over a uint16_t field writes its 2 bytes only */
    const lloc_param_desc_t *good = lloc_params_by_name("integ.good_after_scans");
    const uint16_t walls_before = c.integ.min_wall_segments;
    v = lloc_param_u32(77u);
    assert_int_equal(lloc_params_set(&c, good->id, &v, &bad), LLOC_OK);
    assert_int_equal(c.integ.good_after_scans, 77u);
    assert_int_equal(c.integ.min_wall_segments, walls_before);
    assert_int_equal(lloc_params_get(&c, good->id, &g), LLOC_OK);
    assert_int_equal(g.type, LLOC_PARAM_U32);
    assert_int_equal(g.v.u32, 77u);
    v = lloc_param_u32(65536u + 7u);  /* would wrap to 7 in the field: refused by the range first */
    assert_int_equal(lloc_params_set(&c, good->id, &v, &bad), LLOC_ERR_RANGE);
    assert_int_equal(c.integ.good_after_scans, 77u);

    lloc_params_reset(&c);
    lloc_config_t d;
    prv_defaults(&d);
    for (size_t i = 0; i < lloc_params_count(); ++i) {
        const lloc_param_desc_t *p = lloc_params_at(i);
        assert_memory_equal((const uint8_t *)&c + p->offset, (const uint8_t *)&d + p->offset, prv_row_size(p));
    }
}

/* Every refusal: the right code, the active config unchanged bit for bit. */
static void test_refused_sets_leave_config_untouched(void **state)
{
    (void)state;
    lloc_config_t c;
    prv_defaults(&c);
    lloc_param_value_t v;
    assert_int_equal(lloc_params_set(&c, lloc_params_by_name("odom.track_m")->id,
                                     (v = lloc_param_real(LLOC_R(0.7)), &v), NULL), LLOC_OK);
    lloc_config_t before;
    memcpy(&before, &c, sizeof c);
    const uint16_t track = lloc_params_by_name("odom.track_m")->id;
    const uint16_t bits = lloc_params_by_name("odom.counter_bits")->id;
    const uint16_t sign = lloc_params_by_name("odom.right_sign")->id;
    struct {
        uint16_t id;
        lloc_param_value_t v;
        lloc_status_t want;
        const char *bad;
    } cases[] = {
        {track, lloc_param_real(LLOC_R(50.0)), LLOC_ERR_RANGE, "odom.track_m"},
        {track, lloc_param_real(LLOC_R(-0.6)), LLOC_ERR_RANGE, "odom.track_m"},
        {track, lloc_param_real(LLOC_R(0.05)), LLOC_ERR_RANGE, "odom.track_m"},  /* open lower edge */
        {track, lloc_param_real(LLOC_R(NAN)), LLOC_ERR_NONFINITE, "odom.track_m"},
        {track, lloc_param_real(LLOC_R(INFINITY)), LLOC_ERR_NONFINITE, "odom.track_m"},
        {track, lloc_param_u32(1u), LLOC_ERR_ARG, NULL},                 /* wrong type */
        {bits, lloc_param_u32(16u), LLOC_ERR_ARG, NULL},                 /* u32 for a u8 */
        {bits, lloc_param_u8(24u), LLOC_ERR_RANGE, "odom.counter_bits"}, /* in the envelope, refused by validate */
        {bits, lloc_param_u8(33u), LLOC_ERR_RANGE, "odom.counter_bits"},
        {sign, lloc_param_i8(0), LLOC_ERR_RANGE, "odom.right_sign"},
        {sign, lloc_param_i8(-2), LLOC_ERR_RANGE, "odom.right_sign"},
        {0x7777u, lloc_param_real(LLOC_R(1.0)), LLOC_ERR_NOT_FOUND, NULL},
        {0u, lloc_param_u8(1u), LLOC_ERR_NOT_FOUND, NULL},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; ++i) {
        const char *bad = "sentinel";
        const lloc_status_t st = lloc_params_set(&c, cases[i].id, &cases[i].v, &bad);
        if (st != cases[i].want) {
            fail_msg("case %zu: %s, want %s", i, lloc_status_str(st), lloc_status_str(cases[i].want));
        }
        if (cases[i].bad == NULL) {
            assert_null(bad);
        } else {
            assert_string_equal(bad, cases[i].bad);
        }
        assert_memory_equal(&c, &before, sizeof c);
    }
    /* a tag value that is no type at all, a U8 value above 255, NULLs */
    lloc_param_value_t junk = lloc_param_u8(7u);
    junk.type = 99u;
    assert_int_equal(lloc_params_set(&c, bits, &junk, NULL), LLOC_ERR_ARG);
    junk = lloc_param_u8(16u);
    junk.v.u32 = 256u + 16u;
    assert_int_equal(lloc_params_set(&c, bits, &junk, NULL), LLOC_ERR_RANGE);
    assert_int_equal(lloc_params_set(&c, bits, NULL, NULL), LLOC_ERR_ARG);
    assert_int_equal(lloc_params_set(NULL, bits, &junk, NULL), LLOC_ERR_ARG);
    assert_int_equal(lloc_params_get(NULL, bits, &junk), LLOC_ERR_ARG);
    assert_int_equal(lloc_params_get(&c, bits, NULL), LLOC_ERR_ARG);
    assert_int_equal(lloc_params_get(&c, 0x7777u, &junk), LLOC_ERR_NOT_FOUND);
    assert_memory_equal(&c, &before, sizeof c);
}

/* ---- the docs table ------------------------------------------------------------------------ */

static void prv_num(char *out, size_t cap, uint8_t type, lloc_param_num_t n)
{
    switch (type) {
    case LLOC_PARAM_REAL: snprintf(out, cap, "%g", (double)n.r); break;
    case LLOC_PARAM_I8: snprintf(out, cap, "%d", (int)n.i32); break;
    default: snprintf(out, cap, "%lu", (unsigned long)n.u32); break;
    }
}

static void prv_row(char *out, size_t cap, const lloc_param_desc_t *d)
{
    char lo[32], hi[32], def[32];
    prv_num(lo, sizeof lo, d->type, d->min);
    prv_num(hi, sizeof hi, d->type, d->max);
    prv_num(def, sizeof def, d->type, d->def);
    snprintf(out, cap, "| 0x%04X | `%s` | %s | %s | %s%s, %s] | %s | %s |", (unsigned)d->id, d->name,
             lloc_params_type_str(d->type), d->unit, d->min_excl ? "(" : "[", lo, hi, def, d->desc);
}

#define PRV_DOC_HEAD "| id | name | type | unit | range | default | meaning |\n|---|---|---|---|---|---|---|\n"

static void test_docs_table_matches(void **state)
{
    (void)state;
    FILE *fp = fopen("docs/config.md", "rb");
    if (fp == NULL) {
        fail_msg("docs/config.md not found (run from the repository root)");
    }
    static char doc[65536];
    const size_t n = fread(doc, 1, sizeof doc - 1, fp);
    fclose(fp);
    doc[n] = '\0';
    /* the generated block, verbatim and contiguous */
    static char want[16384];
    size_t len = (size_t)snprintf(want, sizeof want, "%s", PRV_DOC_HEAD);
    for (size_t i = 0; i < lloc_params_count(); ++i) {
        char row[512];
        prv_row(row, sizeof row, lloc_params_at(i));
        len += (size_t)snprintf(want + len, sizeof want - len, "%s\n", row);
    }
    if (strstr(doc, want) == NULL) {
        fail_msg("docs/config.md does not contain the current table; regenerate with "
                 "build/asan/tests/test_params --doc-table. Expected:\n%s", want);
    }
}

/* The restart-only rows (docs/app.md "What changes live"), and the copy/compare helpers the app
 * uses on them. */
static void test_restart_rows_copy_and_same(void **state)
{
    (void)state;
    static const char *const restart[] = {"odom.track_m", "odom.counter_bits", "ekf.gate_prob",
                                          "ekf.init_sigma_xy_m", "ekf.init_sigma_theta_rad", "loc.map_source",
                                          "loc.start_unknown", "app.x0_m", "app.y0_m", "app.theta0_rad",
                                          "lrf.baud"};
    size_t n = 0;
    for (size_t i = 0; i < lloc_params_count(); ++i) {
        n += lloc_params_needs_restart(lloc_params_at(i)) ? 1u : 0u;
    }
    assert_int_equal(n, sizeof restart / sizeof restart[0]);
    for (size_t i = 0; i < sizeof restart / sizeof restart[0]; ++i) {
        assert_true(lloc_params_needs_restart(lloc_params_by_name(restart[i])));
    }
    assert_false(lloc_params_needs_restart(lloc_params_by_name("lines.dist_thresh_m")));
    assert_false(lloc_params_needs_restart(lloc_params_by_name("loc.reloc_auto")));
    assert_false(lloc_params_needs_restart(lloc_params_by_name("integ.lost_after_ms")));
    assert_false(lloc_params_needs_restart(lloc_params_by_name("reloc.budget_ops")));
    assert_false(lloc_params_needs_restart(NULL));

    lloc_config_t a, b;
    lloc_config_default(&a);
    lloc_config_default(&b);
    const lloc_param_desc_t *track = lloc_params_by_name("odom.track_m");
    const lloc_param_desc_t *bits = lloc_params_by_name("odom.counter_bits");
    assert_true(lloc_params_same(&a, &b, track));
    b.odom.track_m = LLOC_R(0.55);
    b.odom.counter_bits = 16u;
    assert_false(lloc_params_same(&a, &b, track));
    assert_false(lloc_params_same(&a, &b, bits));
    lloc_params_copy(&a, &b, track);
    assert_true(a.odom.track_m == LLOC_R(0.55));
    assert_true(lloc_params_same(&a, &b, track));
    assert_false(lloc_params_same(&a, &b, bits));  /* only the row asked for was copied */
    lloc_params_copy(&a, &b, bits);
    assert_int_equal(a.odom.counter_bits, 16);
}

int main(int argc, char **argv)
{
    if (argc > 1 && strcmp(argv[1], "--doc-table") == 0) {
        printf("%s", PRV_DOC_HEAD);
        for (size_t i = 0; i < lloc_params_count(); ++i) {
            char row[512];
            prv_row(row, sizeof row, lloc_params_at(i));
            printf("%s\n", row);
        }
        return 0;
    }
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_table_covers_every_field),
        cmocka_unit_test(test_ids_unique_and_in_module_range),
        cmocka_unit_test(test_defaults_equal_config_default),
        cmocka_unit_test(test_reset_equals_config_default),
        cmocka_unit_test(test_ranges_agree_with_validate),
        cmocka_unit_test(test_set_get_round_trip),
        cmocka_unit_test(test_refused_sets_leave_config_untouched),
        cmocka_unit_test(test_docs_table_matches),
        cmocka_unit_test(test_restart_rows_copy_and_same),
    };
    return cmocka_run_group_tests_name("params", tests, NULL, NULL);
}
