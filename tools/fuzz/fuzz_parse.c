/* Decimal text -> numbers (firmware/drivers/src/parse.c) against the C library.
 *
 * Input: the text (up to the first NUL, at most 4095 bytes). The grammar of lineloc/parse.h is
 * recognised here a second time, independently (prv_class), and then:
 *   - text outside it is LLOC_ERR_FORMAT for the reals and the integers (the nonfinite words:
 *     LLOC_ERR_NONFINITE for the reals);
 *   - a real is bit for bit what glibc's strtof / strtod make of it (they round correctly), or
 *     LLOC_ERR_RANGE exactly where they overflow to infinity or underflow a nonzero text to 0;
 *   - an integer is strtoll's value, or LLOC_ERR_RANGE where strtoll says ERANGE or the value is
 *     outside the bounds asked for (here [INT32_MIN, UINT32_MAX], the app's widest);
 *   - a float read back from its %.9g text, and a double from %.17g, is the same bits;
 *   - on an error nothing is written. */
#include <errno.h>

#include "fuzz_util.h"

#include "lineloc/parse.h"

typedef enum { PRV_BAD, PRV_REAL, PRV_INT, PRV_NONFINITE } prv_class_t;

static bool prv_digit(char c)
{
    return c >= '0' && c <= '9';
}

static bool prv_ieq(const char *s, const char *lower)
{
    for (; *lower != '\0'; s++, lower++) {
        if (*s == '\0' || (*s | 0x20) != *lower) {
            return false;
        }
    }
    return *s == '\0';
}

/* [sign] (digits [. digits] | . digits) [e [sign] digits]; an integer has neither part */
static prv_class_t prv_class(const char *s)
{
    if (*s == '+' || *s == '-') {
        s++;
    }
    if (prv_ieq(s, "inf") || prv_ieq(s, "infinity") || prv_ieq(s, "nan")) {
        return PRV_NONFINITE;
    }
    size_t before = 0u, after = 0u;
    bool dot = false, expo = false;
    for (; prv_digit(*s); s++) {
        before++;
    }
    if (*s == '.') {
        dot = true;
        for (s++; prv_digit(*s); s++) {
            after++;
        }
    }
    if (before + after == 0u) {
        return PRV_BAD;
    }
    if (*s == 'e' || *s == 'E') {
        expo = true;
        s++;
        if (*s == '+' || *s == '-') {
            s++;
        }
        if (!prv_digit(*s)) {
            return PRV_BAD;
        }
        while (prv_digit(*s)) {
            s++;
        }
    }
    if (*s != '\0') {
        return PRV_BAD;
    }
    return (!dot && !expo) ? PRV_INT : PRV_REAL;
}

/* "nan(" chars ")" in any case: the parser calls it nonfinite, strtod reads it as a NaN */
static bool prv_nan_chars(const char *s)
{
    if (*s == '+' || *s == '-') {
        s++;
    }
    if ((s[0] | 0x20) != 'n' || (s[1] | 0x20) != 'a' || (s[2] | 0x20) != 'n' || s[3] != '(') {
        return false;
    }
    s += 4;
    while (prv_digit(*s) || ((*s | 0x20) >= 'a' && (*s | 0x20) <= 'z') || *s == '_') {
        s++;
    }
    return s[0] == ')' && s[1] == '\0';
}

static void prv_real(const char *text, prv_class_t cls)
{
    float f = 7.0f;
    double d = 7.0;
    const lloc_status_t s32 = lloc_parse_f32(text, &f);
    const lloc_status_t s64 = lloc_parse_f64(text, &d);
    if (cls == PRV_BAD) {
        FUZZ_CHECK(s32 == LLOC_ERR_FORMAT && s64 == LLOC_ERR_FORMAT);
        FUZZ_CHECK(f == 7.0f && d == 7.0);
        return;
    }
    if (cls == PRV_NONFINITE) {
        FUZZ_CHECK(s32 == LLOC_ERR_NONFINITE && s64 == LLOC_ERR_NONFINITE);
        return;
    }
    char *end = NULL;
    errno = 0;
    const float lf = strtof(text, &end);
    const bool range32 = isinf(lf) || (lf == 0.0f && errno == ERANGE);
    FUZZ_CHECK(*end == '\0');
    FUZZ_CHECK(s32 == (range32 ? LLOC_ERR_RANGE : LLOC_OK));
    if (s32 == LLOC_OK) {
        FUZZ_CHECK(memcmp(&f, &lf, sizeof f) == 0);
        char buf[48];
        (void)snprintf(buf, sizeof buf, "%.9g", (double)f);
        float back = 0.0f;
        FUZZ_CHECK(lloc_parse_f32(buf, &back) == LLOC_OK && memcmp(&back, &f, sizeof f) == 0);
    }
    errno = 0;
    const double ld = strtod(text, &end);
    const bool range64 = isinf(ld) || (ld == 0.0 && errno == ERANGE);
    FUZZ_CHECK(*end == '\0');
    FUZZ_CHECK(s64 == (range64 ? LLOC_ERR_RANGE : LLOC_OK));
    if (s64 == LLOC_OK) {
        FUZZ_CHECK(memcmp(&d, &ld, sizeof d) == 0);
        char buf[48];
        (void)snprintf(buf, sizeof buf, "%.17g", d);
        double back = 0.0;
        FUZZ_CHECK(lloc_parse_f64(buf, &back) == LLOC_OK && memcmp(&back, &d, sizeof d) == 0);
    }
}

static void prv_int(const char *text, prv_class_t cls)
{
    int64_t v = 7;
    const lloc_status_t st = lloc_parse_int(text, INT32_MIN, UINT32_MAX, &v);
    if (cls != PRV_INT) {
        FUZZ_CHECK(st == LLOC_ERR_FORMAT && v == 7);
        return;
    }
    char *end = NULL;
    errno = 0;
    const long long want = strtoll(text, &end, 10);
    FUZZ_CHECK(*end == '\0');
    const bool range = errno == ERANGE || want < INT32_MIN || want > (long long)UINT32_MAX;
    FUZZ_CHECK(st == (range ? LLOC_ERR_RANGE : LLOC_OK));
    FUZZ_CHECK(st == LLOC_OK ? v == want : v == 7);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static char text[4096];
    const size_t n = size < sizeof text - 1u ? size : sizeof text - 1u;
    memcpy(text, data, n);
    text[n] = '\0';
    prv_class_t cls = prv_class(text);
    if (cls == PRV_BAD && prv_nan_chars(text)) {
        cls = PRV_NONFINITE;
    }
    prv_real(text, cls);
    prv_int(text, cls);
    return 0;
}
