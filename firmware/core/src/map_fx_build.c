/* Segments between frames and the first-scan map in fixed point (map_fx_build.h). */
#include "lineloc/map_fx_build.h"

#include <string.h>

/* pose + R (x, y) for Q2.30 c, s and Q18.14 x, y, saturated to Q18.14 (map_fx.h): every product is
 * below 2^61, the sum below 2^62 */
static void prv_point(const lloc_fx_point_t *p, lloc_q2_30_t c, lloc_q2_30_t s, const lloc_fx_pose_t *pose,
                      lloc_fx_point_t *out, lloc_fx_stats_t *fx)
{
    lloc_map_fx_to_world(pose, c, s, p->x_mm_q14, p->y_mm_q14, 30u, out, fx);
}

lloc_status_t lloc_fx_segment_rigid(const lloc_fx_segment_t *seg, const lloc_fx_pose_t *pose, lloc_fx_segment_t *out,
                                    lloc_fx_stats_t *fx)
{
    if (seg == NULL || pose == NULL || out == NULL) {
        return LLOC_ERR_ARG;
    }
    lloc_fx_stats_t st;
    lloc_fx_stats_reset(&st);
    /* worked on in place in *out (out may be seg: a copy onto itself is exact), every field read
     * before it is written */
    *out = *seg;
    lloc_fx_segment_t *w = out;
    lloc_q2_30_t c = 0;
    lloc_q2_30_t s = 0;
    lloc_fx_sincos(pose->theta_bam32, &s, &c);
    prv_point(&w->p1, c, s, pose, &w->p1, &st);
    prv_point(&w->p2, c, s, pose, &w->p2, &st);

    const lloc_bam32_t alpha = lloc_fx_angle_add(w->psi_bam32, pose->theta_bam32);
    lloc_q2_30_t sa = 0;
    lloc_q2_30_t ca = 0;
    lloc_fx_sincos(alpha, &sa, &ca);
    /* r = rho + x cos(alpha) + y sin(alpha); k = dr/dalpha = -x sin(alpha) + y cos(alpha): Q18.14 */
    /* (x ca + y sa, -x sa + y ca) unrounded: the rotation by -alpha, Q44 */
    int64_t pk[2];
    lloc_map_fx_rot(ca, -sa, pose->x_mm_q14, pose->y_mm_q14, 0u, pk);
    const int64_t r = (int64_t)w->rho_mm_q14 + lloc_fx_rshr64(pk[0], 30u);
    /* k in Q20.44 (not rounded to Q14: k^2 aa is the largest term of var rho' far from the origin) */
    const int64_t k_q44 = pk[1];
    const bool neg = r < 0;
    w->psi_bam32 = neg ? lloc_fx_angle_add(alpha, LLOC_BAM32_MIN) : alpha;
    w->rho_mm_q14 = lloc_fx_sat32(neg ? -r : r, &st);

    /* the covariance through J = [[1, 0], [sg k, sg]]: k (Q44 mm/rad) x aa (Q50 rad^2) = Q94 -> Q40 */
    const int64_t ab_in = w->cov_psi_rho_q40;
    const int64_t k_aa_q40 = lloc_fx_mul64(k_q44, w->cov_psi2_q50, 54u, &st);
    const int64_t ab_q40 = lloc_fx_add64(k_aa_q40, ab_in, &st);
    w->cov_psi_rho_q40 = neg ? -ab_q40 : ab_q40;
    /* bb' = k (k aa) + 2 k ab + bb: Q44 x Q40 = Q84 -> Q28 (the factor 2 in the shift) */
    const int64_t t1 = lloc_fx_mul64(k_q44, k_aa_q40, 56u, &st);
    const int64_t t2 = lloc_fx_mul64(k_q44, ab_in, 55u, &st);
    w->cov_rho2_q28 = lloc_fx_add64(lloc_fx_add64(t1, t2, &st), w->cov_rho2_q28, &st);
    /* dbias: dpsi/db unchanged; drho/db' = sg (k dpsi/db + drho/db): Q44 x Q40 = Q84 -> Q30 */
    const int64_t db = lloc_fx_add64(lloc_fx_mul64(k_q44, w->dpsi_db_q40, 54u, &st), w->drho_db_q30, &st);
    w->drho_db_q30 = neg ? -db : db;
    if (fx != NULL) {
        fx->n_overflow += st.n_overflow;
        fx->n_div_zero += st.n_div_zero;
    }
    return lloc_fx_stats_status(&st);
}

lloc_status_t lloc_map_fx_line_from_segment(const lloc_fx_segment_t *seg_world, lloc_fx_mapline_t *out,
                                            lloc_fx_stats_t *fx)
{
    if (seg_world == NULL || out == NULL) {
        return LLOC_ERR_ARG;
    }
    lloc_fx_stats_t st;
    lloc_fx_stats_reset(&st);
    (void)memset(out, 0, sizeof *out);
    out->p1 = seg_world->p1;
    out->p2 = seg_world->p2;
    out->alpha_bam32 = seg_world->psi_bam32;
    out->r_mm_q14 = seg_world->rho_mm_q14;
    lloc_map_fx_seg_cov(seg_world, &out->cov, &st);  /* rad^2 Q50, rad mm Q40, mm^2 Q28 -> Q24 milli-units */
    if (fx != NULL) {
        fx->n_overflow += st.n_overflow;
        fx->n_div_zero += st.n_div_zero;
    }
    return lloc_fx_stats_status(&st);
}

/* The first error a refused segment gives the call (FULL ends it). true: stop. */
static bool prv_add_one(lloc_fx_map_t *map, const lloc_fx_segment_t *seg, const lloc_fx_pose_t *pose, size_t *added,
                        lloc_status_t *first, lloc_fx_stats_t *fx)
{
    lloc_fx_segment_t w;
    lloc_fx_mapline_t ml;
    lloc_status_t st = lloc_fx_segment_rigid(seg, pose, &w, fx);
    if (st == LLOC_OK) {
        st = lloc_map_fx_line_from_segment(&w, &ml, fx);
    }
    if (st == LLOC_OK) {
        st = lloc_map_fx_add(map, &ml);
    }
    if (st == LLOC_OK) {
        ++*added;
    } else if (*first == LLOC_OK) {
        *first = st;
    }
    return st == LLOC_ERR_FULL;
}

lloc_status_t lloc_map_fx_build_anchored(lloc_fx_map_t *map, const lloc_fx_segment_t *segs_robot, size_t n,
                                         const lloc_fx_pose_t *pose, const lloc_q40_24_t *P3x3, size_t *n_added,
                                         lloc_fx_stats_t *fx)
{
    size_t added = 0u;
    lloc_status_t first = LLOC_OK;
    if (map == NULL || pose == NULL || (segs_robot == NULL && n > 0u)) {
        if (n_added != NULL) {
            *n_added = 0u;
        }
        return LLOC_ERR_ARG;
    }
    lloc_map_fx_init(map);  /* empty, in the store, anchor off */
    for (size_t i = 0; i < n; ++i) {
        if (prv_add_one(map, &segs_robot[i], pose, &added, &first, fx)) {
            break;
        }
    }
    if (P3x3 != NULL && map->n > 0u) {
        map->anchor_on = 1u;
        map->anchor_pose = *pose;
        for (int i = 0; i < 3; ++i) {
            for (int j = 0; j < 3; ++j) {
                const int64_t a = P3x3[i * 3 + j];
                const int64_t b = P3x3[j * 3 + i];
                map->anchor_P[i][j] = lloc_fx_asr64(a, 1u) + lloc_fx_asr64(b, 1u) + ((a & b) & 1);  /* (a + b) / 2 */
            }
        }
    }
    if (n_added != NULL) {
        *n_added = added;
    }
    return first;
}
