/* Config store: round trip, blank flash -> defaults with the flag, a corrupt newest bank -> the
 * older one (every byte), sequence wrap, images from other firmware (unknown / missing ids,
 * double-width reals), refused images, flash errors, write alignment and NOR discipline, and
 * power loss at every byte event of a save (torn writes and torn erases in both directions). */
#include "test_util.h"

#include <string.h>

#include "fake_flash.h"
#include "lineloc/config_store.h"
#include "lineloc/params.h"

#define BANK_SIZE 1024u  /* the smallest real bank: one STM32F103 page (ports/stm32f1/flash_f1.c) */

/* Every parameter equal, bit for bit. */
static bool prv_same_cfg(const lloc_config_t *a, const lloc_config_t *b)
{
    for (size_t i = 0; i < lloc_params_count(); ++i) {
        const lloc_param_desc_t *d = lloc_params_at(i);
        if (memcmp((const uint8_t *)a + d->offset, (const uint8_t *)b + d->offset, lloc_params_size(d)) != 0) {
            return false;
        }
    }
    return true;
}

static void prv_defaults(lloc_config_t *c)
{
    memset(c, 0, sizeof *c);
    lloc_config_default(c);
}

/* A random valid configuration (every parameter moved), reproducible from the rng. */
static void prv_random_cfg(lloc_rng_t *r, lloc_config_t *c)
{
    prv_defaults(c);
    for (size_t i = 0; i < lloc_params_count(); ++i) {
        const lloc_param_desc_t *d = lloc_params_at(i);
        /* Cross-field rules (lines.dist_thresh_min_m <= lines.dist_thresh_max_m, ...) refuse some
         * combinations of individually valid values: draw again, a bounded number of times. */
        for (int attempt = 0;; ++attempt) {
        lloc_param_value_t v;
        v.type = d->type;
        switch (d->type) {
        case LLOC_PARAM_REAL: {
            const double lo = (double)d->min.r;
            const double hi = (double)d->max.r;
            v.v.r = (lloc_real_t)lloc_rng_range(r, lo + 0.001 * (hi - lo), hi);
            break;
        }
        case LLOC_PARAM_I8: v.v.i32 = lloc_rng_uniform(r) < 0.5 ? -1 : 1; break;
        case LLOC_PARAM_U8: v.v.u32 = d->min.u32 + (lloc_rng_uniform(r) < 0.5 ? 0u : d->max.u32 - d->min.u32); break;
        default:
            v.v.u32 = d->min.u32 + (uint32_t)(lloc_rng_uniform(r) * (double)(d->max.u32 - d->min.u32));
            if (attempt >= 10) {  /* a set-valued rule (lrf.baud in {9600, ..., 500000}): its edges */
                v.v.u32 = lloc_rng_uniform(r) < 0.5 ? d->min.u32 : d->max.u32;
            }
            break;
        }
        const char *bad = NULL;
        if (lloc_params_set(c, d->id, &v, &bad) == LLOC_OK) {
            break;
        }
        if (attempt >= 50) {
            fail_msg("random values for %s refused 50 times", d->name);
        }
        }
    }
    const char *bad = NULL;
    assert_int_equal(lloc_config_validate(c, &bad), LLOC_OK);
}

/* A fresh store on ff after a "restart": init + load. */
static lloc_cfg_load_info_t prv_restart(lloc_fake_flash_t *ff, lloc_cfg_store_t *st, lloc_config_t *out)
{
    lloc_cfg_load_info_t info;
    assert_int_equal(lloc_cfg_store_init(st, &ff->iface), LLOC_OK);
    memset(out, 0x5A, sizeof *out);
    assert_int_equal(lloc_cfg_store_load(st, out, &info), LLOC_OK);
    return info;
}

static void prv_save_ok(lloc_cfg_store_t *st, const lloc_config_t *c)
{
    const char *bad = "x";
    assert_int_equal(lloc_cfg_store_save(st, c, &bad), LLOC_OK);
    assert_null(bad);
}

/* ---- an independent writer of the documented image format (docs/config.md) ----------------- */

typedef struct {
    uint8_t body[BANK_SIZE];
    uint32_t len;
} prv_img_t;

static void prv_rec(prv_img_t *im, uint16_t id, uint8_t type, const void *val, uint8_t len)
{
    uint8_t *p = im->body + im->len;
    p[0] = (uint8_t)id;
    p[1] = (uint8_t)(id >> 8);
    p[2] = type;
    p[3] = len;
    memcpy(p + 4, val, len);  /* the test host is little-endian, like the format */
    im->len += 4u + len;
}

static void prv_put32(uint8_t *p, uint32_t v) { memcpy(p, &v, 4); }

static void prv_write_image(lloc_fake_flash_t *ff, uint8_t bank, uint32_t seq, const prv_img_t *im, uint16_t version)
{
    uint8_t *m = ff->mem[bank];
    memset(m, 0xFF, ff->bank_size);
    prv_put32(m + 0, 0x46434C4Cu);
    m[4] = (uint8_t)version;
    m[5] = (uint8_t)(version >> 8);
    m[6] = 32;
    m[7] = 0;
    prv_put32(m + 8, seq);
    prv_put32(m + 12, im->len);
    prv_put32(m + 16, lloc_cfg_store_crc32(0, im->body, im->len));
    prv_put32(m + 20, lloc_cfg_store_crc32(0, m, 20));
    prv_put32(m + 24, 0x3CC3A55Au);
    memcpy(m + 32, im->body, im->len);
}

/* ---- tests ----------------------------------------------------------------------------------- */

static void test_crc32_and_seq_compare(void **state)
{
    (void)state;
    const uint8_t check[] = "123456789";
    assert_int_equal(lloc_cfg_store_crc32(0, check, 9), 0xCBF43926u);  /* the CRC-32 check value */
    /* chaining equals one pass */
    assert_int_equal(lloc_cfg_store_crc32(lloc_cfg_store_crc32(0, check, 4), check + 4, 5), 0xCBF43926u);
    assert_int_equal(lloc_cfg_store_crc32(0, check, 0), 0u);
    assert_true(lloc_cfg_store_seq_newer(2u, 1u));
    assert_false(lloc_cfg_store_seq_newer(1u, 2u));
    assert_false(lloc_cfg_store_seq_newer(7u, 7u));
    assert_true(lloc_cfg_store_seq_newer(0u, 0xFFFFFFFFu));
    assert_false(lloc_cfg_store_seq_newer(0xFFFFFFFFu, 0u));
    assert_true(lloc_cfg_store_seq_newer(5u, 0xFFFFFFF0u));
}

static void test_arguments_and_state(void **state)
{
    (void)state;
    static lloc_fake_flash_t ff;
    lloc_fake_flash_init(&ff, BANK_SIZE);
    lloc_cfg_store_t st;
    lloc_cfg_flash_t bad = ff.iface;
    bad.bank_size = 60u;
    assert_int_equal(lloc_cfg_store_init(&st, &bad), LLOC_ERR_ARG);
    bad.bank_size = 100u;  /* not a multiple of the write alignment */
    assert_int_equal(lloc_cfg_store_init(&st, &bad), LLOC_ERR_ARG);
    bad = ff.iface;
    bad.write = NULL;
    assert_int_equal(lloc_cfg_store_init(&st, &bad), LLOC_ERR_ARG);
    assert_int_equal(lloc_cfg_store_init(NULL, &ff.iface), LLOC_ERR_ARG);
    assert_int_equal(lloc_cfg_store_init(&st, NULL), LLOC_ERR_ARG);
    assert_int_equal(lloc_cfg_store_init(&st, &ff.iface), LLOC_OK);
    lloc_config_t c;
    prv_defaults(&c);
    /* save before load would not know which bank to keep */
    assert_int_equal(lloc_cfg_store_save(&st, &c, NULL), LLOC_ERR_STATE);
    assert_int_equal(ff.n_erase + ff.n_write, 0u);
    assert_int_equal(lloc_cfg_store_load(&st, NULL, NULL), LLOC_ERR_ARG);
    assert_int_equal(lloc_cfg_store_load(NULL, &c, NULL), LLOC_ERR_ARG);
    assert_int_equal(lloc_cfg_store_load(&st, &c, NULL), LLOC_OK);  /* info is optional */
    assert_int_equal(lloc_cfg_store_save(&st, NULL, NULL), LLOC_ERR_ARG);
    /* an invalid config is refused before the flash is touched */
    c.odom.track_m = LLOC_R(-1.0);
    const char *badf = NULL;
    assert_int_equal(lloc_cfg_store_save(&st, &c, &badf), LLOC_ERR_RANGE);
    assert_string_equal(badf, "odom.track_m");
    assert_int_equal(ff.n_erase + ff.n_write, 0u);
}

static void test_blank_flash_gives_defaults_with_flag(void **state)
{
    (void)state;
    static lloc_fake_flash_t ff;
    lloc_fake_flash_init(&ff, BANK_SIZE);
    lloc_cfg_store_t st;
    lloc_config_t c, d;
    const lloc_cfg_load_info_t info = prv_restart(&ff, &st, &c);
    prv_defaults(&d);
    assert_true(prv_same_cfg(&c, &d));
    assert_int_equal(info.source, LLOC_CFG_SRC_DEFAULTS);
    assert_int_equal(info.bank, LLOC_CFG_BANK_NONE);
    assert_int_equal(info.bank_status[0], LLOC_ERR_FORMAT);
    assert_int_equal(info.bank_status[1], LLOC_ERR_FORMAT);
    assert_int_equal(st.active_bank, LLOC_CFG_BANK_NONE);
    /* garbage in both banks: still defaults, no crash */
    lloc_rng_t r;
    lloc_rng_seed(&r, 11);
    for (uint32_t i = 0; i < BANK_SIZE; ++i) {
        ff.mem[0][i] = (uint8_t)(lloc_rng_uniform(&r) * 256.0);
        ff.mem[1][i] = (uint8_t)(lloc_rng_uniform(&r) * 256.0);
    }
    assert_int_equal(prv_restart(&ff, &st, &c).source, LLOC_CFG_SRC_DEFAULTS);
    assert_true(prv_same_cfg(&c, &d));
}

static void test_round_trip_and_bank_alternation(void **state)
{
    (void)state;
    static lloc_fake_flash_t ff;
    lloc_fake_flash_init(&ff, BANK_SIZE);
    lloc_cfg_store_t st;
    lloc_config_t c, got;
    (void)prv_restart(&ff, &st, &got);
    lloc_rng_t r;
    lloc_rng_seed(&r, 1);
    for (uint32_t k = 1; k <= 6; ++k) {
        prv_random_cfg(&r, &c);
        prv_save_ok(&st, &c);
        assert_int_equal(st.active_bank, (k - 1u) % 2u);  /* bank 0, 1, 0, ... */
        /* the commit word (header bytes 24..31) is the last thing programmed */
        assert_int_equal(ff.last_write_bank, st.active_bank);
        assert_int_equal(ff.last_write_offset, 24u);
        assert_int_equal(ff.last_write_len, 8u);
        assert_int_equal(st.seq, k);
        lloc_cfg_store_t st2;
        const lloc_cfg_load_info_t info = prv_restart(&ff, &st2, &got);
        assert_true(prv_same_cfg(&got, &c));
        assert_int_equal(info.source, LLOC_CFG_SRC_FLASH);
        assert_int_equal(info.bank, (k - 1u) % 2u);
        assert_int_equal(info.seq, k);
        assert_int_equal(info.n_records, lloc_params_count());
        assert_int_equal(info.n_unknown, 0);
        assert_int_equal(info.n_missing, 0);
        assert_int_equal(info.bank_status[info.bank], LLOC_OK);
        if (k >= 2) {
            assert_int_equal(info.bank_status[1u - info.bank], LLOC_OK);  /* the previous one is kept */
        }
    }
    /* the store only ever programmed erased, aligned flash inside the bank */
    assert_int_equal(ff.misaligned, 0u);
    assert_int_equal(ff.overwrites, 0u);
    assert_int_equal(ff.out_of_bounds, 0u);
    assert_int_equal(ff.n_erase, 6u);
    assert_true(lloc_cfg_store_body_len() + LLOC_CFG_STORE_HDR_LEN <= BANK_SIZE);
}

/* Any single corrupted byte of the newest bank (header or body) -> the older bank, exactly. */
static void test_corrupt_newest_bank_falls_back_to_older(void **state)
{
    (void)state;
    static lloc_fake_flash_t ff;
    lloc_fake_flash_init(&ff, BANK_SIZE);
    lloc_cfg_store_t st;
    lloc_config_t c1, c2, got;
    lloc_rng_t r;
    lloc_rng_seed(&r, 2);
    (void)prv_restart(&ff, &st, &got);
    prv_random_cfg(&r, &c1);
    prv_save_ok(&st, &c1);  /* bank 0, seq 1 */
    prv_random_cfg(&r, &c2);
    prv_save_ok(&st, &c2);  /* bank 1, seq 2 */
    const uint32_t used = LLOC_CFG_STORE_HDR_LEN + lloc_cfg_store_body_len();
    unsigned n_crc = 0;
    for (uint32_t off = 0; off < used; ++off) {
        if (off >= 28u && off < 32u) {
            continue;  /* the reserved word after the commit is not covered (documented) */
        }
        for (unsigned bit = 0; bit < 8u; bit += 3u) {
            ff.mem[1][off] ^= (uint8_t)(1u << bit);
            lloc_cfg_store_t st2;
            const lloc_cfg_load_info_t info = prv_restart(&ff, &st2, &got);
            if (info.bank != 0u || !prv_same_cfg(&got, &c1)) {
                fail_msg("flip at byte %u bit %u: loaded bank %u", (unsigned)off, bit, (unsigned)info.bank);
            }
            assert_int_not_equal(info.bank_status[1], LLOC_OK);
            n_crc += info.bank_status[1] == LLOC_ERR_CRC;
            /* the next save must outrank the refused bank and go into it (bank 0 is kept) */
            ff.mem[1][off] ^= (uint8_t)(1u << bit);
        }
    }
    assert_true(n_crc > 0u);
    /* corrupt body CRC specifically: status says CRC */
    ff.mem[1][LLOC_CFG_STORE_HDR_LEN + 5u] ^= 0x10u;
    lloc_cfg_store_t st3;
    lloc_cfg_load_info_t info = prv_restart(&ff, &st3, &got);
    assert_int_equal(info.bank_status[1], LLOC_ERR_CRC);
    assert_int_equal(info.bank, 0u);
    assert_int_equal(info.seq, 1u);
    /* saving now replaces the corrupt bank, keeps bank 0, and outranks seq 2 */
    lloc_config_t c3;
    prv_random_cfg(&r, &c3);
    prv_save_ok(&st3, &c3);
    info = prv_restart(&ff, &st3, &got);
    assert_int_equal(info.bank, 1u);
    assert_int_equal(info.seq, 3u);
    assert_true(prv_same_cfg(&got, &c3));
}

static void test_sequence_wrap(void **state)
{
    (void)state;
    static lloc_fake_flash_t ff;
    lloc_fake_flash_init(&ff, BANK_SIZE);
    lloc_cfg_store_t st;
    lloc_config_t a, b, c, got;
    lloc_rng_t r;
    lloc_rng_seed(&r, 3);
    (void)prv_restart(&ff, &st, &got);
    st.seq = 0xFFFFFFFEu;  /* as if after four billion saves */
    prv_random_cfg(&r, &a);
    prv_save_ok(&st, &a);
    lloc_cfg_load_info_t info = prv_restart(&ff, &st, &got);
    assert_int_equal(info.seq, 0xFFFFFFFFu);
    assert_true(prv_same_cfg(&got, &a));
    prv_random_cfg(&r, &b);
    prv_save_ok(&st, &b);
    assert_int_equal(st.seq, 0u);
    info = prv_restart(&ff, &st, &got);
    assert_int_equal(info.seq, 0u);  /* 0 is newer than 0xFFFFFFFF */
    assert_int_equal(info.bank, 1u);
    assert_true(prv_same_cfg(&got, &b));
    prv_random_cfg(&r, &c);
    prv_save_ok(&st, &c);
    info = prv_restart(&ff, &st, &got);
    assert_int_equal(info.seq, 1u);
    assert_int_equal(info.bank, 0u);
    assert_true(prv_same_cfg(&got, &c));
}

/* An image from other firmware: unknown ids skipped and counted, missing ids defaulted, a real
 * written by the double build read by the float build. */
static void test_foreign_image_unknown_and_missing_ids(void **state)
{
    (void)state;
    static lloc_fake_flash_t ff;
    lloc_fake_flash_init(&ff, BANK_SIZE);
    prv_img_t im;
    memset(&im, 0, sizeof im);
    const float track = 0.55f;
    const double wheel = 0.125;
    const uint8_t bits = 16u;
    const int8_t sign = -1;
    const uint32_t ticks = 4000u;
    const uint8_t future[5] = {1, 2, 3, 4, 5};
    prv_rec(&im, lloc_params_by_name("odom.track_m")->id, LLOC_PARAM_REAL, &track, 4);
    prv_rec(&im, 0x7F01u, 9u, future, 5);  /* a newer firmware's parameter of an unknown type */
    prv_rec(&im, lloc_params_by_name("odom.wheel_diameter_m")->id, LLOC_PARAM_REAL, &wheel, 8);
    prv_rec(&im, lloc_params_by_name("odom.counter_bits")->id, LLOC_PARAM_U8, &bits, 1);
    prv_rec(&im, lloc_params_by_name("odom.left_sign")->id, LLOC_PARAM_I8, &sign, 1);
    prv_rec(&im, 0x0FFEu, LLOC_PARAM_U32, &ticks, 4);  /* unknown id of a known type */
    prv_rec(&im, lloc_params_by_name("odom.ticks_per_rev")->id, LLOC_PARAM_U32, &ticks, 4);
    prv_write_image(&ff, 1, 9u, &im, 1);
    lloc_cfg_store_t st;
    lloc_config_t got, want;
    const lloc_cfg_load_info_t info = prv_restart(&ff, &st, &got);
    assert_int_equal(info.source, LLOC_CFG_SRC_FLASH);
    assert_int_equal(info.bank, 1u);
    assert_int_equal(info.seq, 9u);
    assert_int_equal(info.n_records, 5);
    assert_int_equal(info.n_unknown, 2);
    assert_int_equal(info.n_missing, lloc_params_count() - 5u);
    prv_defaults(&want);
    want.odom.track_m = (lloc_real_t)track;
    want.odom.wheel_diameter_m = (lloc_real_t)wheel;
    want.odom.counter_bits = 16u;
    want.odom.left_sign = -1;
    want.odom.ticks_per_rev = 4000u;
    assert_true(prv_same_cfg(&got, &want));
    /* the next save goes to the other bank and outranks seq 9 */
    prv_save_ok(&st, &got);
    assert_int_equal(st.active_bank, 0u);
    assert_int_equal(st.seq, 10u);
}

/* Images that are intact (CRC fine) but must not be trusted: the older bank is used. */
static void test_refused_images(void **state)
{
    (void)state;
    static lloc_fake_flash_t ff;
    const uint16_t bits_id = lloc_params_by_name("odom.counter_bits")->id;
    const uint16_t track_id = lloc_params_by_name("odom.track_m")->id;
    const float track_ok = 0.4f, track_bad = 9.0f, track_nan = NAN;
    const uint8_t bits20 = 20u, bits16 = 16u;
    struct {
        const char *what;
        lloc_status_t want;
    } cases[] = {
        {"value out of the row's range", LLOC_ERR_RANGE},
        {"NaN", LLOC_ERR_RANGE},
        {"inside the envelope, refused by lloc_config_validate", LLOC_ERR_RANGE},
        {"known id, wrong type", LLOC_ERR_FORMAT},
        {"known id, wrong length", LLOC_ERR_FORMAT},
        {"duplicate id", LLOC_ERR_FORMAT},
        {"record cut by the body length", LLOC_ERR_FORMAT},
        {"format version 2", LLOC_ERR_FORMAT},
    };
    for (size_t k = 0; k < sizeof cases / sizeof cases[0]; ++k) {
        lloc_fake_flash_init(&ff, BANK_SIZE);
        prv_img_t old, im;
        memset(&old, 0, sizeof old);
        memset(&im, 0, sizeof im);
        prv_rec(&old, track_id, LLOC_PARAM_REAL, &track_ok, 4);
        prv_write_image(&ff, 0, 1u, &old, 1);
        uint16_t version = 1;
        switch (k) {
        case 0: prv_rec(&im, track_id, LLOC_PARAM_REAL, &track_bad, 4); break;
        case 1: prv_rec(&im, track_id, LLOC_PARAM_REAL, &track_nan, 4); break;
        case 2: prv_rec(&im, bits_id, LLOC_PARAM_U8, &bits20, 1); break;
        case 3: prv_rec(&im, bits_id, LLOC_PARAM_I8, &bits16, 1); break;
        case 4: prv_rec(&im, bits_id, LLOC_PARAM_U8, &track_ok, 4); break;
        case 5:
            prv_rec(&im, bits_id, LLOC_PARAM_U8, &bits16, 1);
            prv_rec(&im, bits_id, LLOC_PARAM_U8, &bits16, 1);
            break;
        case 6:
            prv_rec(&im, track_id, LLOC_PARAM_REAL, &track_ok, 4);
            im.len -= 2u;
            break;
        default:
            prv_rec(&im, track_id, LLOC_PARAM_REAL, &track_ok, 4);
            version = 2;
            break;
        }
        prv_write_image(&ff, 1, 2u, &im, version);
        lloc_cfg_store_t st;
        lloc_config_t got;
        const lloc_cfg_load_info_t info = prv_restart(&ff, &st, &got);
        if (info.bank_status[1] != cases[k].want || info.bank != 0u) {
            fail_msg("%s: bank 1 %s, loaded bank %u", cases[k].what, lloc_status_str(info.bank_status[1]),
                     (unsigned)info.bank);
        }
        assert_true(got.odom.track_m == (lloc_real_t)track_ok);
    }
}

static void test_flash_errors_keep_the_active_bank(void **state)
{
    (void)state;
    static lloc_fake_flash_t ff;
    lloc_fake_flash_init(&ff, BANK_SIZE);
    lloc_cfg_store_t st;
    lloc_config_t c1, c2, got;
    lloc_rng_t r;
    lloc_rng_seed(&r, 4);
    (void)prv_restart(&ff, &st, &got);
    prv_random_cfg(&r, &c1);
    prv_save_ok(&st, &c1);
    prv_random_cfg(&r, &c2);
    ff.fail_erase = true;
    assert_int_equal(lloc_cfg_store_save(&st, &c2, NULL), LLOC_ERR_IO);
    ff.fail_erase = false;
    ff.fail_write = true;
    assert_int_equal(lloc_cfg_store_save(&st, &c2, NULL), LLOC_ERR_IO);
    ff.fail_write = false;
    assert_int_equal(st.active_bank, 0u);
    assert_int_equal(st.seq, 1u);
    lloc_cfg_load_info_t info = prv_restart(&ff, &st, &got);
    assert_int_equal(info.bank, 0u);
    assert_true(prv_same_cfg(&got, &c1));
    /* a read failure makes the bank unusable, not the load */
    ff.fail_read = true;
    info = prv_restart(&ff, &st, &got);
    ff.fail_read = false;
    assert_int_equal(info.source, LLOC_CFG_SRC_DEFAULTS);
    assert_int_equal(info.bank_status[0], LLOC_ERR_IO);
    /* a bank too small for the body: refused before touching the flash */
    static lloc_fake_flash_t tiny;
    lloc_fake_flash_init(&tiny, 64u);
    (void)prv_restart(&tiny, &st, &got);
    assert_int_equal(lloc_cfg_store_save(&st, &c1, NULL), LLOC_ERR_FULL);
    assert_int_equal(tiny.n_erase + tiny.n_write, 0u);
}

/* ---- a flash that stores a wrong byte and reports success ----------------------------------- */

/* Wraps a fake flash: the write that covers image offset `at` stores that byte XOR `mask`. With
 * `recrc`, the header write also carries the CRCs of the body as the flash holds it, so the bank is
 * intact and committed but holds another value than the one saved (a consistent lie: only the
 * read-back's comparison of the values can see it). */
typedef struct {
    lloc_fake_flash_t *ff;
    lloc_cfg_flash_t iface;
    uint32_t at;
    uint8_t mask;
    bool recrc;
} prv_liar_t;

#define PRV_COMMIT_AT 24u /* the header's commit word (docs/config.md, the header's layout) */

static lloc_status_t prv_liar_erase(void *ctx, uint8_t bank)
{
    const prv_liar_t *l = ctx;
    return l->ff->iface.erase(l->ff->iface.ctx, bank);
}

static lloc_status_t prv_liar_read(void *ctx, uint8_t bank, uint32_t off, uint8_t *dst, uint32_t n)
{
    const prv_liar_t *l = ctx;
    return l->ff->iface.read(l->ff->iface.ctx, bank, off, dst, n);
}

static lloc_status_t prv_liar_write(void *ctx, uint8_t bank, uint32_t off, const uint8_t *src, uint32_t n)
{
    const prv_liar_t *l = ctx;
    uint8_t tmp[LLOC_FAKE_FLASH_MAX];
    assert_true(n <= sizeof tmp);
    memcpy(tmp, src, n);
    if (l->at >= off && l->at - off < n) {
        tmp[l->at - off] ^= l->mask;
    }
    if (l->recrc && off == 0u && n >= 24u) {  /* the header without its commit word */
        uint32_t body_len;
        memcpy(&body_len, tmp + 12, 4);
        prv_put32(tmp + 16, lloc_cfg_store_crc32(0u, l->ff->mem[bank] + LLOC_CFG_STORE_HDR_LEN, body_len));
        prv_put32(tmp + 20, lloc_cfg_store_crc32(0u, tmp, 20));
    }
    return l->ff->iface.write(l->ff->iface.ctx, bank, off, tmp, n);
}

static void prv_liar_init(prv_liar_t *l, lloc_fake_flash_t *ff, uint32_t at, uint8_t mask, bool recrc)
{
    l->ff = ff;
    l->iface = ff->iface;
    l->iface.ctx = l;
    l->iface.erase = prv_liar_erase;
    l->iface.write = prv_liar_write;
    l->iface.read = prv_liar_read;
    l->at = at;
    l->mask = mask;
    l->recrc = recrc;
}

/* Any wrong byte of the header (its checked words) or the body: the save reports LLOC_ERR_IO, the
 * store keeps the active bank and its sequence, and the next start loads the older configuration. */
static void test_save_reports_a_wrong_byte(void **state)
{
    (void)state;
    static lloc_fake_flash_t ff;
    lloc_cfg_store_t st;
    lloc_config_t c1, c2, got;
    lloc_rng_t r;
    lloc_rng_seed(&r, 11);
    prv_random_cfg(&r, &c1);
    prv_random_cfg(&r, &c2);
    const uint32_t end = LLOC_CFG_STORE_HDR_LEN + lloc_cfg_store_body_len();
    unsigned n_tried = 0u;
    for (uint32_t at = 0u; at < end; ++at) {
        if (at >= 28u && at < LLOC_CFG_STORE_HDR_LEN) {
            continue;  /* the commit word's padding: no check covers it (docs/config.md) */
        }
        lloc_fake_flash_init(&ff, BANK_SIZE);
        (void)prv_restart(&ff, &st, &got);
        prv_save_ok(&st, &c1);
        prv_liar_t liar;
        prv_liar_init(&liar, &ff, at, (uint8_t)(1u << (at % 8u)), false);
        assert_int_equal(lloc_cfg_store_init(&st, &liar.iface), LLOC_OK);
        assert_int_equal(lloc_cfg_store_load(&st, &got, NULL), LLOC_OK);
        assert_int_equal(lloc_cfg_store_save(&st, &c2, NULL), LLOC_ERR_IO);
        assert_int_equal(st.active_bank, 0u);
        assert_int_equal(st.seq, 1u);
        const lloc_cfg_load_info_t info = prv_restart(&ff, &st, &got);
        assert_int_equal(info.bank, 0u);
        assert_true(prv_same_cfg(&got, &c1));
        ++n_tried;
    }
    assert_true(n_tried > 400u);
    /* the same flash without the fault: the save goes through (the wrapper itself is transparent) */
    lloc_fake_flash_init(&ff, BANK_SIZE);
    prv_liar_t ok;
    prv_liar_init(&ok, &ff, UINT32_MAX, 0u, true);
    assert_int_equal(lloc_cfg_store_init(&st, &ok.iface), LLOC_OK);
    assert_int_equal(lloc_cfg_store_load(&st, &got, NULL), LLOC_OK);
    prv_save_ok(&st, &c2);
}

/* A bank whose CRCs agree with a wrong value (ts_s's last mantissa bit, still in range): only the
 * read-back's value comparison can refuse it, and it does before the commit word is written, so
 * the refused bank is never committed and the next start loads the configuration saved before it
 * (with none before it: the defaults). */
static void test_save_compares_the_values_read_back(void **state)
{
    (void)state;
    static lloc_fake_flash_t ff;
    lloc_cfg_store_t st;
    lloc_config_t c1, c2, got, dflt;
    lloc_rng_t r;
    lloc_rng_seed(&r, 12);
    prv_random_cfg(&r, &c1);
    prv_random_cfg(&r, &c2);
    prv_defaults(&dflt);
    const lloc_param_desc_t *first = lloc_params_at(0);
    assert_int_equal(first->id, 0x0001u);  /* ts_s, the first record: its value's low byte at 36 */
    for (unsigned n_prior = 0u; n_prior < 2u; ++n_prior) {
        lloc_fake_flash_init(&ff, BANK_SIZE);
        (void)prv_restart(&ff, &st, &got);
        if (n_prior > 0u) {
            prv_save_ok(&st, &c1);
        }
        prv_liar_t liar;
        prv_liar_init(&liar, &ff, LLOC_CFG_STORE_HDR_LEN + LLOC_CFG_STORE_REC_HDR, 0x01u, true);
        assert_int_equal(lloc_cfg_store_init(&st, &liar.iface), LLOC_OK);
        assert_int_equal(lloc_cfg_store_load(&st, &got, NULL), LLOC_OK);
        assert_int_equal(lloc_cfg_store_save(&st, &c2, NULL), LLOC_ERR_IO);
        assert_int_equal(st.active_bank, n_prior > 0u ? 0u : LLOC_CFG_BANK_NONE);
        /* the refused bank holds the wrong value with agreeing CRCs, but no commit word */
        const uint8_t bad = n_prior > 0u ? 1u : 0u;
        assert_true(ff.mem[bad][PRV_COMMIT_AT] == 0xFFu && ff.mem[bad][PRV_COMMIT_AT + 3u] == 0xFFu);
        const lloc_cfg_load_info_t info = prv_restart(&ff, &st, &got);
        assert_int_equal(info.bank_status[bad], LLOC_ERR_FORMAT);
        if (n_prior > 0u) {
            assert_int_equal(info.source, LLOC_CFG_SRC_FLASH);
            assert_int_equal(info.bank, 0u);
            assert_true(prv_same_cfg(&got, &c1));
        } else {
            assert_int_equal(info.source, LLOC_CFG_SRC_DEFAULTS);
            assert_true(prv_same_cfg(&got, &dflt));
        }
        /* the same store saves cleanly once the flash is honest again, over the refused bank */
        prv_save_ok(&st, &c2);
        (void)prv_restart(&ff, &st, &got);
        assert_true(prv_same_cfg(&got, &c2));
    }
}

/* ---- power loss ------------------------------------------------------------------------------ */

typedef struct {
    unsigned n_old;
    unsigned n_new;
    uint64_t events;   /* byte events of an uninterrupted save */
} prv_cut_stats_t;

/* Bring ff into the given history (n_prior saves of prior[]), then interrupt a save of next at
 * every byte event k and check the restarted load; finally a clean save still works. */
static prv_cut_stats_t prv_cut_everywhere(unsigned n_prior, bool erase_descending, uint64_t seed)
{
    static lloc_fake_flash_t ff;
    static uint8_t snap[2][LLOC_FAKE_FLASH_MAX];
    lloc_fake_flash_init(&ff, BANK_SIZE);
    ff.erase_descending = erase_descending;
    lloc_rng_t r;
    lloc_rng_seed(&r, seed);
    lloc_cfg_store_t st;
    lloc_config_t old, next, after, got, dflt;
    prv_defaults(&dflt);
    (void)prv_restart(&ff, &st, &got);
    for (unsigned i = 0; i < n_prior; ++i) {
        prv_random_cfg(&r, &old);
        prv_save_ok(&st, &old);
    }
    prv_random_cfg(&r, &next);
    prv_random_cfg(&r, &after);
    memcpy(snap, ff.mem, sizeof snap);

    /* the uninterrupted save: how many byte events it takes */
    prv_cut_stats_t s = {0, 0, 0};
    {
        lloc_cfg_store_t st1;
        (void)prv_restart(&ff, &st1, &got);
        const uint64_t e0 = ff.events;
        prv_save_ok(&st1, &next);
        s.events = ff.events - e0;
    }
    for (uint64_t k = 0; k <= s.events; ++k) {
        memcpy(ff.mem, snap, sizeof snap);
        lloc_fake_flash_power_on(&ff);
        lloc_cfg_store_t st1;
        (void)prv_restart(&ff, &st1, &got);  /* boot: the store learns which bank is active */
        if (k < s.events) {
            lloc_fake_flash_cut_after(&ff, k, seed * 1000003u + k);
            /* the save cannot complete; power is gone, what it returns no longer matters */
            const lloc_status_t ignored = lloc_cfg_store_save(&st1, &next, NULL);
            (void)ignored;
            assert_true(ff.dead);
        } else {
            prv_save_ok(&st1, &next);
        }
        lloc_fake_flash_power_on(&ff);
        lloc_cfg_store_t st2;
        const lloc_cfg_load_info_t info = prv_restart(&ff, &st2, &got);
        const bool is_new = prv_same_cfg(&got, &next) && info.source == LLOC_CFG_SRC_FLASH;
        const bool is_old = n_prior > 0 ? (prv_same_cfg(&got, &old) && info.source == LLOC_CFG_SRC_FLASH)
                                        : (prv_same_cfg(&got, &dflt) && info.source == LLOC_CFG_SRC_DEFAULTS);
        if (!is_new && !is_old) {
            fail_msg("cut at event %lu of %lu (prior %u, erase %s): neither old nor new (source %u bank %u)",
                     (unsigned long)k, (unsigned long)s.events, n_prior, erase_descending ? "down" : "up",
                     (unsigned)info.source, (unsigned)info.bank);
        }
        if (k == s.events) {
            assert_true(is_new);
        }
        s.n_old += is_old;
        s.n_new += is_new && !is_old;
        /* life goes on: the next clean save after the restart lands and wins */
        prv_save_ok(&st2, &after);
        lloc_cfg_store_t st3;
        const lloc_cfg_load_info_t info3 = prv_restart(&ff, &st3, &got);
        if (!prv_same_cfg(&got, &after)) {
            fail_msg("cut at %lu: the save after the restart was lost (bank %u)", (unsigned long)k,
                     (unsigned)info3.bank);
        }
        assert_int_equal(ff.overwrites, 0u);
    }
    return s;
}

static void test_power_loss_at_every_byte(void **state)
{
    (void)state;
    for (unsigned prior = 0; prior <= 3; ++prior) {  /* blank, one bank, both banks (twice) */
        for (int down = 0; down < 2; ++down) {
            const prv_cut_stats_t s = prv_cut_everywhere(prior, down != 0, 100u + prior * 2u + (unsigned)down);
            print_message("# power loss: prior saves %u, erase %s: %lu events, %u old, %u new\n", prior,
                          down ? "down" : "up", (unsigned long)s.events, s.n_old, s.n_new);
            /* both outcomes occur: cuts before the commit keep the old, the last event(s) give the new */
            assert_true(s.n_old > 0u);
            assert_true(s.n_new > 0u);
            assert_true(s.n_old + s.n_new == s.events + 1u);
        }
    }
}

/* Random histories: saves interrupted at random events, restarts in between. The loaded config
 * is always the one before the last save attempt or the one it tried to write. */
static void test_power_loss_random_histories(void **state)
{
    (void)state;
    static lloc_fake_flash_t ff;
    lloc_fake_flash_init(&ff, BANK_SIZE);
    lloc_rng_t r;
    lloc_rng_seed(&r, 77);
    lloc_cfg_store_t st;
    lloc_config_t cur, next, got;
    lloc_cfg_load_info_t info = prv_restart(&ff, &st, &cur);
    assert_int_equal(info.source, LLOC_CFG_SRC_DEFAULTS);
    const uint64_t full = 2u * BANK_SIZE;  /* more than one save's events */
    unsigned cuts = 0;
    for (int step = 0; step < 400; ++step) {
        prv_random_cfg(&r, &next);
        ff.erase_descending = lloc_rng_uniform(&r) < 0.5;
        const bool cut = lloc_rng_uniform(&r) < 0.7;
        if (cut) {
            lloc_fake_flash_cut_after(&ff, (uint64_t)(lloc_rng_uniform(&r) * (double)full), (uint64_t)step + 1u);
        }
        const lloc_status_t sst = lloc_cfg_store_save(&st, &next, NULL);
        const bool died = ff.dead;
        cuts += died;
        lloc_fake_flash_power_on(&ff);
        if (!died) {
            assert_int_equal(sst, LLOC_OK);
        }
        info = prv_restart(&ff, &st, &got);
        if (!died) {
            assert_true(prv_same_cfg(&got, &next));
        } else if (!prv_same_cfg(&got, &next) && !prv_same_cfg(&got, &cur)) {
            fail_msg("step %d: loaded neither the previous nor the attempted config", step);
        }
        cur = got;
    }
    assert_true(cuts > 100u);
    assert_int_equal(ff.overwrites, 0u);
    assert_int_equal(ff.misaligned, 0u);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_crc32_and_seq_compare),
        cmocka_unit_test(test_arguments_and_state),
        cmocka_unit_test(test_blank_flash_gives_defaults_with_flag),
        cmocka_unit_test(test_round_trip_and_bank_alternation),
        cmocka_unit_test(test_corrupt_newest_bank_falls_back_to_older),
        cmocka_unit_test(test_sequence_wrap),
        cmocka_unit_test(test_foreign_image_unknown_and_missing_ids),
        cmocka_unit_test(test_refused_images),
        cmocka_unit_test(test_flash_errors_keep_the_active_bank),
        cmocka_unit_test(test_save_reports_a_wrong_byte),
        cmocka_unit_test(test_save_compares_the_values_read_back),
        cmocka_unit_test(test_power_loss_at_every_byte),
        cmocka_unit_test(test_power_loss_random_histories),
    };
    return cmocka_run_group_tests_name("config_store", tests, NULL, NULL);
}
