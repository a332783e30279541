/* The parameter table (see params.h). To add a parameter: one row below, with a new id from
 * its module's range; the tests check ids, defaults and coverage against lloc_config_t. */
#include "lineloc/params.h"

#include <string.h>

#include "lineloc/f32i.h"

/* Compile-time proof that the type tag matches the field's C type: a mismatch makes the array
 * size negative. Evaluates to 0, so it can be added to the offset. */
/* (field and ctype are a member and a type name: they cannot be parenthesised, MISRA 20.7 too) */
#define PRV_TYPE_OK(field, ctype) \
    (0u * sizeof(char[_Generic(((lloc_config_t *)0)->field, ctype: 1, default: -1)])) /* NOLINT(bugprone-macro-parentheses) */

#if LLOC_CFG_PARAMS_DESC
#define PRV_DESC(u, d) , .unit = (u), .desc = (d)
#else
#define PRV_DESC(u, d)
#endif

/* log2 of a field's size (1, 2, 4 or 8 bytes) */
#define PRV_LOG2(n) ((n) == 1u ? 0u : ((n) == 2u ? 1u : ((n) == 4u ? 2u : 3u)))
#define PRV_ROW(id_, name_, field, ctype, tag, mem, excl, unit_, lo, hi, def_, desc_)        \
    {                                                                                        \
        .id = (id_), .type = (tag), .min_excl = (excl) ? 1u : 0u, .name = (name_),              \
        .min = {.mem = (lo)}, .max = {.mem = (hi)}, .def = {.mem = (def_)},                  \
        .offset = (unsigned int)(offsetof(lloc_config_t, field) + PRV_TYPE_OK(field, ctype)), \
        .size_log2 = PRV_LOG2(sizeof(ctype)) PRV_DESC(unit_, desc_)                           \
    }
_Static_assert(sizeof(lloc_config_t) <= 1024u, "lloc_param_desc_t.offset is 10 bits");
_Static_assert(LLOC_PARAM_U32 <= 7u, "lloc_param_desc_t.type is 3 bits");

/* One row per parameter; ranges mirror the lloc_*_cfg_validate functions. */
#define PRV_REAL(id, name, field, excl, unit, lo, hi, def, desc) \
    PRV_ROW(id, name, field, lloc_real_t, LLOC_PARAM_REAL, r, excl, unit, LLOC_R(lo), LLOC_R(hi), LLOC_R(def), desc)
#define PRV_U8(id, name, field, unit, lo, hi, def, desc) \
    PRV_ROW(id, name, field, uint8_t, LLOC_PARAM_U8, u32, false, unit, lo, hi, def, desc)
#define PRV_I8(id, name, field, unit, lo, hi, def, desc) \
    PRV_ROW(id, name, field, int8_t, LLOC_PARAM_I8, i32, false, unit, lo, hi, def, desc)
#define PRV_U32(id, name, field, unit, lo, hi, def, desc) \
    PRV_ROW(id, name, field, uint32_t, LLOC_PARAM_U32, u32, false, unit, lo, hi, def, desc)
/* a uint16_t field: a U32 value on the wire and in flash (the range keeps it within 16 bits) */
#define PRV_U16(id, name, field, unit, lo, hi, def, desc) \
    PRV_ROW(id, name, field, uint16_t, LLOC_PARAM_U32, u32, false, unit, lo, hi, def, desc)

static const lloc_param_desc_t prv_table[] = {
    /* 0x0001.. top level */
    PRV_REAL(0x0001u, "ts_s", ts_s, false, "s", 0.01, 1.0, 0.1,
             "nominal cycle period (paper: 100 ms); the firmware schedules by app.cycle_us"),
    /* 0x0100.. odom */
    PRV_REAL(0x0100u, "odom.wheel_diameter_m", odom.wheel_diameter_m, true, "m", 0.01, 2.0, 0.10,
             "wheel diameter (paper: 10 cm)"),
    PRV_REAL(0x0101u, "odom.track_m", odom.track_m, true, "m", 0.05, 5.0, 0.60,
             "distance between the wheels L (paper: 60 cm)"),
    PRV_U32(0x0102u, "odom.ticks_per_rev", odom.ticks_per_rev, "1", 1u, 1u << 24, 2048u,
            "encoder counts per wheel revolution after quadrature"),
    PRV_U8(0x0103u, "odom.counter_bits", odom.counter_bits, "1", 16u, 32u, 32u,
           "encoder counter width: 16 or 32"),
    PRV_I8(0x0104u, "odom.left_sign", odom.left_sign, "1", -1, 1, 1,
           "left counter direction for forward travel: +1 or -1"),
    PRV_I8(0x0105u, "odom.right_sign", odom.right_sign, "1", -1, 1, 1,
           "right counter direction for forward travel: +1 or -1"),
    PRV_REAL(0x0106u, "odom.max_wheel_speed_m_s", odom.max_wheel_speed_m_s, true, "m/s", 0.0, 20.0, 2.0,
             "faster encoder steps are rejected as jumps"),
    PRV_REAL(0x0107u, "odom.wheel_ratio", odom.wheel_ratio, false, "1", 0.8, 1.25, 1.0,
             "right wheel diameter over the left's (odom.wheel_diameter_m is their mean)"),
    /* 0x0200.. ekf */
    PRV_U8(0x0200u, "ekf.predict_mode", ekf.predict_mode, "1", LLOC_PREDICT_EULER, LLOC_PREDICT_MIDPOINT,
           LLOC_PREDICT_MIDPOINT, "0 = Euler (paper eq. 1), 1 = midpoint heading"),
    PRV_REAL(0x0201u, "ekf.input_noise_delta", ekf.input_noise_delta, false, "1", 0.0, 1.0, 0.01,
             "wheel travel variance factor delta (paper eq. 7: 0.01)"),
    PRV_REAL(0x0202u, "ekf.q_floor_xy_m2_s", ekf.q_floor_xy_m2_s, false, "m^2/s", 0.0, 1.0, 1e-6,
             "process-noise floor on x and y"),
    PRV_REAL(0x0203u, "ekf.q_floor_theta_rad2_s", ekf.q_floor_theta_rad2_s, false, "rad^2/s", 0.0, 1.0, 1e-6,
             "process-noise floor on theta"),
    PRV_REAL(0x0204u, "ekf.heading_var_rad2", ekf.heading_var_rad2, true, "rad^2", 0.0, 10.0, 0.0265,
             "camera heading variance (paper: 0.0265)"),
    PRV_REAL(0x0205u, "ekf.gate_prob", ekf.gate_prob, false, "1", 0.5, 0.99999, 0.999,
             "chi-square gate probability"),
    PRV_REAL(0x0206u, "ekf.init_sigma_xy_m", ekf.init_sigma_xy_m, true, "m", 0.0, 100.0, 0.05,
             "initial standard deviation of x and y"),
    PRV_REAL(0x0207u, "ekf.init_sigma_theta_rad", ekf.init_sigma_theta_rad, true, "rad", 0.0, 4.0, 0.05,
             "initial standard deviation of theta"),
    PRV_U8(0x0208u, "ekf.odo_model", ekf.odo_model, "1", LLOC_ODO_PAPER, LLOC_ODO_DISTANCE, LLOC_ODO_DISTANCE,
           "odometry noise: 0 = paper eq. 7 (delta d^2 per cycle), 1 = per distance and turn + systematic"),
    PRV_REAL(0x0209u, "ekf.wheel_var_m2_per_m", ekf.wheel_var_m2_per_m, false, "m^2/m", 0.0, 0.1, 1e-4,
             "random wheel travel variance per metre of that wheel's travel (odo_model 1)"),
    PRV_REAL(0x020Au, "ekf.turn_var_rad2_per_rad", ekf.turn_var_rad2_per_rad, false, "rad^2/rad", 0.0, 0.1, 1e-4,
             "heading variance per radian turned (odo_model 1)"),
    PRV_REAL(0x020Bu, "ekf.wheel_scale_sigma", ekf.wheel_scale_sigma, false, "1", 0.0, 0.2, 0.005,
             "systematic wheel travel scale error per wheel, 1 sigma (odo_model 1, consider)"),
    PRV_REAL(0x020Cu, "ekf.track_sigma", ekf.track_sigma, false, "1", 0.0, 0.2, 0.01,
             "systematic effective track error, 1 sigma (odo_model 1, consider)"),
    PRV_U8(0x020Du, "ekf.map_model", ekf.map_model, "1", LLOC_MAP_ERR_NOISE, LLOC_MAP_ERR_CONSIDER,
           LLOC_MAP_ERR_CONSIDER, "map line error: 0 = fresh noise every update, 1 = consider state (a bias)"),
    PRV_REAL(0x020Eu, "ekf.lrf_bias_sigma_m", ekf.lrf_bias_sigma_m, false, "m", 0.0, 1.0, 0.01,
             "LRF systematic range error per wall, 1 sigma, carried with a given map's wall error"),
    /* 0x0300.. lines (paper §III.A.1) */
    PRV_U8(0x0300u, "lines.algorithm", lines.algorithm, "1", 0u, LLOC_LINES_ALGO_MAX, 0u,
           "0 = the paper's sequential least squares, 1 = split-and-merge"),
    PRV_U8(0x0301u, "lines.fit", lines.fit, "1", 0u, 1u, 0u,
           "0 = total least squares (normal form), 1 = paper eqs. 19-20 slope/intercept"),
    PRV_U8(0x0302u, "lines.dynamic_threshold", lines.dynamic_threshold, "1", 0u, 1u, 0u,
           "1 = the paper's dynamic threshold (LSQ only)"),
    PRV_U8(0x0303u, "lines.refine_ends", lines.refine_ends, "1", 0u, 1u, 1u,
           "1 = claim neighbours and trim end points at corners (not in the paper)"),
    PRV_U32(0x0304u, "lines.n1", lines.n1, "1", 3u, LLOC_LINES_MAX_N1, 10u, "group size N1"),
    PRV_U32(0x0305u, "lines.min_points", lines.min_points, "1", 2u, 1000u, 8u,
            "fewer points make no segment"),
    PRV_U32(0x0306u, "lines.max_skip", lines.max_skip, "1", 0u, 100u, 2u,
            "LSQ growth: consecutive outliers tolerated"),
    PRV_REAL(0x0307u, "lines.n2_frac", lines.n2_frac, true, "1", 0.0, 1.0, 0.75,
             "N2 = ceil(n2_frac * N1) inliers (paper: 0.75)"),
    PRV_REAL(0x0308u, "lines.min_range_m", lines.min_range_m, false, "m", 0.0, 10.0, 0.40,
             "nearer beams dropped (paper: 40 cm)"),
    PRV_REAL(0x0309u, "lines.max_range_m", lines.max_range_m, true, "m", 0.40, 1000.0, 30.0,
             "farther beams dropped (must exceed lines.min_range_m)"),
    PRV_REAL(0x030Au, "lines.dist_thresh_m", lines.dist_thresh_m, true, "m", 0.0, 5.0, 0.05,
             "disT: fixed point-to-line threshold"),
    PRV_REAL(0x030Bu, "lines.dist_thresh_max_m", lines.dist_thresh_max_m, false, "m", 0.02, 5.0, 0.10,
             "disTmax: largest dynamic threshold (>= lines.dist_thresh_min_m)"),
    PRV_REAL(0x030Cu, "lines.dyn_scale", lines.dyn_scale, false, "1", 1.0, 10.0, 3.0,
             "dynamic threshold = dyn_scale * N2-th smallest distance (paper: 1)"),
    PRV_REAL(0x030Du, "lines.dist_thresh_min_m", lines.dist_thresh_min_m, false, "m", 0.0, 0.10, 0.02,
             "floor of the dynamic threshold (paper: 0; <= lines.dist_thresh_max_m)"),
    PRV_REAL(0x030Eu, "lines.max_gap_m", lines.max_gap_m, true, "m", 0.0, 100.0, 0.25,
             "a larger jump between neighbours ends a segment"),
    PRV_REAL(0x030Fu, "lines.sigma_r0_m", lines.sigma_r0_m, false, "m", 0.0, 1.0, 0.01,
             "range noise model: constant part"),
    PRV_REAL(0x0310u, "lines.sigma_r1", lines.sigma_r1, false, "m/m", 0.0, 0.1, 0.0,
             "range noise model: part proportional to range"),
    PRV_REAL(0x0311u, "lines.sigma_phi_rad", lines.sigma_phi_rad, false, "rad", 0.0, 0.1, 0.0,
             "bearing noise"),
    PRV_U8(0x0312u, "lines.deskew", lines.deskew, "1", 0u, 1u, 1u,
           "1 = move each beam's point to the scan's reference time (sensor twist given)"),
    PRV_U8(0x0313u, "lines.n_sweeps", lines.n_sweeps, "1", 1u, 4u, 2u,
           "interlaced mirror sweeps per scan (LMS 2xx at 0.5 deg: 2)"),
    PRV_REAL(0x0314u, "lines.sweep_s", lines.sweep_s, true, "s", 0.0, 1.0, 1.0 / 75.0,
             "one mirror sweep (LMS 2xx: 1/75 s)"),
    PRV_REAL(0x0315u, "lines.fov_share", lines.fov_share, true, "1", 0.0, 1.0, 0.5,
             "share of a sweep the field of view takes (LMS 2xx: 180/360)"),
    PRV_REAL(0x0316u, "lines.sigma_bias_m", lines.sigma_bias_m, false, "m", 0.0, 0.5, 0.02,
             "range error common to all beams of a segment, 1 sigma (LMS 221: +-35 mm systematic)"),
    PRV_REAL(0x0317u, "lines.min_length_m", lines.min_length_m, false, "m", 0.0, 100.0, 0.3,
             "shorter segments are dropped"),
    PRV_REAL(0x0318u, "lines.sigma_tilt_m", lines.sigma_tilt_m, false, "m", 0.0, 0.5, 0.01,
             "how much that error differs between a segment's ends, 1 sigma (a tilt)"),
    /* 0x0400.. match (paper §III.A.2) */
    PRV_REAL(0x0400u, "match.overlap_t_m", match.overlap_t_m, true, "m", 0.0, 20.0, 2.5,
             "T: overlap-rate threshold"),
    PRV_REAL(0x0401u, "match.t_rho_m2", match.t_rho_m2, true, "m^2", 0.0, 100.0, 0.09,
             "T_rho on (rho_L - rho_G)^2"),
    PRV_REAL(0x0402u, "match.t_psi_rad2", match.t_psi_rad2, true, "rad^2", 0.0, 2.4674, 0.0685,
             "T_psi on wrap(psi_L - psi_G)^2"),
    PRV_U8(0x0403u, "match.use_mahalanobis", match.use_mahalanobis, "1", 0u, 1u, 0u,
           "1 = add the chi-square gate with both covariances"),
    PRV_REAL(0x0404u, "match.mahal_prob", match.mahal_prob, false, "1", 0.5, 0.99999, 0.999,
             "chi-square gate probability (2 dof)"),
    PRV_REAL(0x0405u, "match.ambiguity_ratio", match.ambiguity_ratio, true, "1", 0.0, 1.0, 0.5,
             "ambiguous if best cost >= ratio * second best; 1 = off"),
    PRV_REAL(0x0406u, "match.overlap_sigmas", match.overlap_sigmas, false, "1", 0.0, 10.0, 3.0,
             "given maps: a segment must overlap its wall's extent within k pose sigma; 0 = off"),
    PRV_REAL(0x0407u, "match.overlap_margin_m", match.overlap_margin_m, true, "m", 0.0, 20.0, 0.15,
             "... plus this margin"),
    /* 0x0600.. localizer cycle (paper Fig. 1) */
    PRV_U8(0x0600u, "loc.mode", loc.mode, "1", LLOC_LOC_MODE_ODOM, LLOC_LOC_MODE_LRF_CAMERA, LLOC_LOC_MODE_LRF_CAMERA,
           "0 = odometry only, 1 = EKF + LRF lines, 2 = EKF + LRF + camera heading (paper Fig. 9)"),
    PRV_U8(0x0601u, "loc.map_source", loc.map_source, "1", LLOC_LOC_MAP_FIRST_SCAN, LLOC_LOC_MAP_GIVEN,
           LLOC_LOC_MAP_FIRST_SCAN, "0 = map built from the first scan (paper), 1 = given map"),
    PRV_U8(0x0602u, "loc.latency_comp", loc.latency_comp, "1", 0u, 1u, 1u,
           "1 = split the prediction at the scan time; 0 = fuse after the full prediction (paper)"),
    PRV_U32(0x0603u, "loc.max_scan_age_us", loc.max_scan_age_us, "us", LLOC_LOC_MIN_AGE_US, LLOC_LOC_MAX_AGE_US,
            200000u, "older scans are rejected and counted"),
    PRV_U32(0x0604u, "loc.max_heading_age_us", loc.max_heading_age_us, "us", LLOC_LOC_MIN_AGE_US,
            LLOC_LOC_MAX_AGE_US, 300000u, "older camera headings are rejected and counted"),
    PRV_REAL(0x0605u, "loc.lrf_x_m", loc.lrf_x_m, false, "m", -5.0, 5.0, 0.0, "LRF origin x in the robot frame"),
    PRV_REAL(0x0606u, "loc.lrf_y_m", loc.lrf_y_m, false, "m", -5.0, 5.0, 0.0, "LRF origin y in the robot frame"),
    PRV_REAL(0x0607u, "loc.lrf_yaw_rad", loc.lrf_yaw_rad, false, "rad", -3.14159265, 3.14159265, 0.0,
             "LRF x axis relative to the robot x axis, CCW"),
    PRV_U8(0x0608u, "loc.start_unknown", loc.start_unknown, "1", 0u, 1u, 0u,
           "1 = the start pose is unknown: start LOST and search the given map (needs loc.map_source 1)"),
    PRV_U8(0x0609u, "loc.reloc_auto", loc.reloc_auto, "1", 0u, 1u, 1u,
           "1 = search the map whenever the integrity monitor says LOST; 0 = only when asked"),
    /* 0x0700.. the firmware application (docs/app.md): 0x0700.. app.*, 0x0710.. lrf.* */
    PRV_U32(0x0700u, "app.cycle_us", app.cycle_us, "us", LLOC_APP_MIN_CYCLE_US, LLOC_APP_MAX_CYCLE_US, 100000u,
            "scheduler period Ts: cycles run at k * cycle_us"),
    PRV_REAL(0x0701u, "app.x0_m", app.x0_m, false, "m", -500.0, 500.0, 0.0, "start pose x (world), used at start"),
    PRV_REAL(0x0702u, "app.y0_m", app.y0_m, false, "m", -500.0, 500.0, 0.0, "start pose y (world), used at start"),
    PRV_REAL(0x0703u, "app.theta0_rad", app.theta0_rad, false, "rad", -3.14159265, 3.14159265, 0.0,
             "start heading (world, CCW), used at start"),
    PRV_U8(0x0704u, "app.telemetry", app.telemetry, "1", 0u, 1u, 1u,
           "1 = per-cycle telemetry (scan, heading, ticks, pose, ...) on the hostlink, 0 = off"),
    PRV_U8(0x0705u, "app.can_pose_period", app.can_pose_period, "cycles", 0u, LLOC_APP_MAX_CAN_POSE_PERIOD, 1u,
           "cycles between LocalizerPose/PoseCov frames on CAN, 0 = none"),
    PRV_U32(0x0710u, "lrf.baud", app.lrf_baud, "baud", 9600u, 500000u, 500000u,
            "LRF streaming rate: 9600, 19200, 38400 or 500000 (LMS 221 on RS-422); at the next start"),
    PRV_U32(0x0711u, "lrf.latency_us", app.lrf_latency_us, "us", 0u, LLOC_APP_MAX_LRF_LATENCY_US, 30000u,
            "scan stamp = arrival of its last byte minus this (LMS sweep-to-output delay)"),
    /* 0x0800.. the integrity monitor (integrity.h): TRACKING / DEGRADED / LOST */
    PRV_U32(0x0800u, "integ.lost_after_ms", integ.lost_after_ms, "ms", 100u, 60000u, 1000u,
            "a run of bad scans this long: LOST"),
    PRV_U32(0x0801u, "integ.degraded_after_ms", integ.degraded_after_ms, "ms", 0u, 60000u, 300u,
            "a run of bad scans this long: DEGRADED (<= integ.lost_after_ms)"),
    PRV_U16(0x0802u, "integ.good_after_scans", integ.good_after_scans, "scans", 1u, 100u, 3u,
            "good scans in a row from DEGRADED back to TRACKING"),
    PRV_U16(0x0803u, "integ.min_wall_segments", integ.min_wall_segments, "1", 1u, 16u, 1u,
            "walls in view: at least this many segments agree with the map or contradict it"),
    PRV_REAL(0x0804u, "integ.min_wall_length_m", integ.min_wall_length_m, false, "m", 0.1, 10.0, 0.5,
             "shorter segments are not counted as walls (people, chair legs)"),
    PRV_REAL(0x0805u, "integ.min_explained_share", integ.min_explained_share, false, "1", 0.0, 1.0, 0.3,
             "a scan with a smaller explained share (agreeing / agreeing + contradicting length) is bad"),
    PRV_REAL(0x0806u, "integ.nis_mean_max", integ.nis_mean_max, false, "1", 1.0, 1000.0, 8.0,
             "windowed mean line NIS above this: DEGRADED (its expectation is 2)"),
    PRV_REAL(0x0807u, "integ.nis_cap", integ.nis_cap, false, "1", 1.0, 1e6, 50.0,
             "one line update's NIS counts at most this in the window"),
    PRV_U16(0x0808u, "integ.heading_reject_count", integ.heading_reject_count, "1", 1u, 1000u, 5u,
            "camera headings rejected in a row: evidence against the estimate"),
    PRV_REAL(0x0809u, "integ.max_sigma_xy_m", integ.max_sigma_xy_m, true, "m", 0.0, 1000.0, 0.5,
             "position sigma of P above this: DEGRADED"),
    PRV_REAL(0x080Au, "integ.max_sigma_theta_rad", integ.max_sigma_theta_rad, true, "rad", 0.0, 3.2, 0.35,
             "heading sigma of P above this: DEGRADED"),
    PRV_REAL(0x080Bu, "integ.lost_sigma_xy_m", integ.lost_sigma_xy_m, true, "m", 0.0, 1000.0, 10.0,
             "sigma of x and y in the covariance reported while LOST"),
    PRV_REAL(0x080Cu, "integ.good_share", integ.good_share, false, "1", 0.0, 1.0, 0.6,
             "a scan with at least this explained share is good: it ends a run of bad ones"),
    PRV_U8(0x080Du, "integ.free_space", integ.free_space, "1", 0u, 1u, 1u,
           "1: with a given map, a wall segment in the map's free space contradicts it"),
    PRV_REAL(0x080Eu, "integ.through_margin_m", integ.through_margin_m, false, "m", 0.01, 5.0, 0.2,
             "a map wall this near a segment (along the ray to it) is at it"),
    PRV_REAL(0x080Fu, "integ.agree_angle_rad", integ.agree_angle_rad, true, "rad", 0.0, 1.0, 0.17,
             "a segment at a map wall agrees with it within this angle"),
    PRV_U32(0x0810u, "integ.blind_after_ms", integ.blind_after_ms, "ms", 0u, 600000u, 1000u,
            "no scan with walls in view this long: DEGRADED (BLIND); 0: never"),
#if LLOC_CFG_RELOC
    /* 0x0900.. the global localization (reloc.h); a build without it (LLOC_CFG_RELOC 0, the
     * stm32f1 image) has no such parameters: they would do nothing */
    PRV_REAL(0x0900u, "reloc.min_pair_angle_rad", reloc.min_pair_angle_rad, false, "rad", 0.05, 1.5, 0.35,
             "segment pairs at least this far from parallel build hypotheses"),
    PRV_REAL(0x0901u, "reloc.angle_tol_rad", reloc.angle_tol_rad, true, "rad", 0.0, 0.3, 0.05,
             "a segment pair's angle difference vs a map line pair's"),
    PRV_REAL(0x0902u, "reloc.length_slack_m", reloc.length_slack_m, false, "m", 0.0, 5.0, 0.3,
             "a map line may be this much shorter than a segment seen of it"),
    PRV_REAL(0x0903u, "reloc.min_seg_length_m", reloc.min_seg_length_m, false, "m", 0.05, 10.0, 0.4,
             "shorter segments build no hypothesis"),
    PRV_REAL(0x0904u, "reloc.heading_gate_sigmas", reloc.heading_gate_sigmas, false, "1", 0.0, 10.0, 3.0,
             "camera prune: |theta - heading| <= k sigma; 0 = off"),
    PRV_REAL(0x0905u, "reloc.match_psi_rad", reloc.match_psi_rad, true, "rad", 0.0, 0.3, 0.05,
             "scoring: a segment is explained by a map line within this angle"),
    PRV_REAL(0x0906u, "reloc.match_rho_m", reloc.match_rho_m, true, "m", 0.0, 1.0, 0.10,
             "scoring: ... and within this distance"),
    PRV_REAL(0x0907u, "reloc.through_margin_m", reloc.through_margin_m, true, "m", 0.0, 5.0, 0.30,
             "a beam this much beyond the map's wall went through it"),
    PRV_U32(0x0908u, "reloc.beam_stride", reloc.beam_stride, "1", 1u, 64u, 6u,
            "every k-th usable beam in the free-space check"),
    PRV_U32(0x0909u, "reloc.budget_ops", reloc.budget_ops, "1", 1000u, 10000000u, 25000u,
            "work units per cycle (one is 28-63 Cortex-M4F instructions)"),
    PRV_U32(0x090Au, "reloc.verify_cycles", reloc.verify_cycles, "scans", 1u, 100u, 5u,
            "scans a hypothesis must survive before it may be accepted"),
    PRV_REAL(0x090Bu, "reloc.min_match_share", reloc.min_match_share, true, "1", 0.0, 1.0, 0.6,
             "a survivor explains at least this share of the scan's segment length"),
    PRV_REAL(0x090Cu, "reloc.max_through_share", reloc.max_through_share, false, "1", 0.0, 1.0, 0.05,
             "... and at most this share of its sampled beams go through walls"),
    PRV_REAL(0x090Du, "reloc.accept_margin", reloc.accept_margin, false, "1", 0.0, 1.0, 0.15,
             "the best's mean score beats every other survivor's by this, else AMBIGUOUS"),
    PRV_REAL(0x090Eu, "reloc.init_sigma_xy_m", reloc.init_sigma_xy_m, true, "m", 0.0, 10.0, 0.15,
             "sigma of x and y of an accepted pose, before its lines are fused"),
    PRV_REAL(0x090Fu, "reloc.init_sigma_theta_rad", reloc.init_sigma_theta_rad, true, "rad", 0.0, 3.2, 0.05,
             "sigma of theta of an accepted pose"),
    PRV_REAL(0x0910u, "reloc.accept_min_score", reloc.accept_min_score, false, "1", 0.0, 1.0, 0.85,
             "the best's mean score is at least this, else it is verified on"),
#endif
};

#define PRV_COUNT (sizeof prv_table / sizeof prv_table[0])
_Static_assert(PRV_COUNT <= LLOC_PARAMS_CAPACITY, "raise LLOC_PARAMS_CAPACITY");

size_t lloc_params_count(void) { return PRV_COUNT; }

const lloc_param_desc_t *lloc_params_at(size_t i) { return i < PRV_COUNT ? &prv_table[i] : NULL; }

const lloc_param_desc_t *lloc_params_by_id(uint16_t id)
{
    for (size_t i = 0; i < PRV_COUNT; ++i) {
        if (prv_table[i].id == id) {
            return &prv_table[i];
        }
    }
    return NULL;
}

const lloc_param_desc_t *lloc_params_by_name(const char *name)
{
    if (name == NULL) {
        return NULL;
    }
    for (size_t i = 0; i < PRV_COUNT; ++i) {
        if (strcmp(prv_table[i].name, name) == 0) {
            return &prv_table[i];
        }
    }
    return NULL;
}

const char *lloc_params_type_str(uint8_t type)
{
    switch (type) {
    case LLOC_PARAM_REAL: return "real";
    case LLOC_PARAM_U8: return "u8";
    case LLOC_PARAM_I8: return "i8";
    case LLOC_PARAM_U32: return "u32";
    default: return "?";
    }
}

lloc_status_t lloc_params_check(const lloc_param_desc_t *d, const lloc_param_value_t *value)
{
    if (d == NULL || value == NULL || value->type != d->type) {
        return LLOC_ERR_ARG;
    }
    bool ok;
    switch (d->type) {
    case LLOC_PARAM_REAL: {
        const lloc_real_t x = value->v.r;
        if (!lloc_rop_finite(x)) {
            return LLOC_ERR_NONFINITE;
        }
        ok = ((d->min_excl != 0u) ? lloc_rop_lt(d->min.r, x) : lloc_rop_le(d->min.r, x)) && lloc_rop_le(x, d->max.r);
        break;
    }
    case LLOC_PARAM_I8:
        ok = value->v.i32 >= INT8_MIN && value->v.i32 <= INT8_MAX && value->v.i32 >= d->min.i32 &&
             value->v.i32 <= d->max.i32;
        break;
    case LLOC_PARAM_U8:
        ok = value->v.u32 <= UINT8_MAX && value->v.u32 >= d->min.u32 && value->v.u32 <= d->max.u32;
        break;
    case LLOC_PARAM_U32:
        ok = value->v.u32 >= d->min.u32 && value->v.u32 <= d->max.u32;
        break;
    default:
        return LLOC_ERR_ARG;
    }
    return ok ? LLOC_OK : LLOC_ERR_RANGE;
}

lloc_status_t lloc_params_get(const lloc_config_t *cfg, uint16_t id, lloc_param_value_t *value)
{
    if (cfg == NULL || value == NULL) {
        return LLOC_ERR_ARG;
    }
    const lloc_param_desc_t *d = lloc_params_by_id(id);
    if (d == NULL) {
        return LLOC_ERR_NOT_FOUND;
    }
    /* memcpy through the byte offset: the field's type (and size) is proven by PRV_TYPE_OK */
    const unsigned char *p = (const unsigned char *)cfg + d->offset;
    value->type = d->type;
    switch (d->type) {
    case LLOC_PARAM_REAL: (void)memcpy(&value->v.r, p, sizeof value->v.r); break;
    case LLOC_PARAM_U8: { uint8_t x; (void)memcpy(&x, p, sizeof x); value->v.u32 = x; break; }
    /* NOLINTNEXTLINE(bugprone-signed-char-misuse,cert-str34-c): an int8_t field, sign-extended on purpose */
    case LLOC_PARAM_I8: { int8_t x; (void)memcpy(&x, p, sizeof x); value->v.i32 = x; break; }
    default:
        if (lloc_params_size(d) == sizeof(uint16_t)) {
            uint16_t x;
            (void)memcpy(&x, p, sizeof x);
            value->v.u32 = x;
        } else {
            (void)memcpy(&value->v.u32, p, sizeof value->v.u32);
        }
        break;
    }
    return LLOC_OK;
}

void lloc_params_poke(lloc_config_t *cfg, const lloc_param_desc_t *d, const lloc_param_value_t *value)
{
    unsigned char *p = (unsigned char *)cfg + d->offset;
    switch (d->type) {
    case LLOC_PARAM_REAL: (void)memcpy(p, &value->v.r, sizeof value->v.r); break;
    case LLOC_PARAM_U8: { const uint8_t x = (uint8_t)value->v.u32; (void)memcpy(p, &x, sizeof x); break; }
    case LLOC_PARAM_I8: { const int8_t x = (int8_t)value->v.i32; (void)memcpy(p, &x, sizeof x); break; }
    default:
        if (lloc_params_size(d) == sizeof(uint16_t)) {
            const uint16_t x = (uint16_t)value->v.u32;  /* the row's range is within 16 bits */
            (void)memcpy(p, &x, sizeof x);
        } else {
            (void)memcpy(p, &value->v.u32, sizeof value->v.u32);
        }
        break;
    }
}

/* Parameters that take effect at the next start (docs/app.md "Parameters at run time"): the
 * running localizer keeps its copy; a change sets LLOC_APP_F_RESTART_PENDING. */
static const uint16_t prv_restart_ids[] = {
    0x0101u, /* odom.track_m: the odometry was initialised with it */
    0x0103u, /* odom.counter_bits: the anchors were taken at that width */
    0x0205u, /* ekf.gate_prob: the chi-square thresholds are computed at init */
    0x0206u, /* ekf.init_sigma_xy_m: the initial covariance */
    0x0207u, /* ekf.init_sigma_theta_rad */
    0x0601u, /* loc.map_source: the map is built or given at start */
    0x0608u, /* loc.start_unknown: the start (LOST, search) is decided at init */
    0x0701u, /* app.x0_m: the start pose */
    0x0702u, /* app.y0_m */
    0x0703u, /* app.theta0_rad */
    0x0710u, /* lrf.baud: the LMS session negotiates it at start */
};

bool lloc_params_needs_restart(const lloc_param_desc_t *d)
{
    if (d == NULL) {
        return false;
    }
    for (size_t i = 0; i < sizeof prv_restart_ids / sizeof prv_restart_ids[0]; ++i) {
        if (prv_restart_ids[i] == d->id) {
            return true;
        }
    }
    return false;
}

void lloc_params_copy(lloc_config_t *dst, const lloc_config_t *src, const lloc_param_desc_t *d)
{
    lloc_param_value_t v;
    if (dst != NULL && d != NULL && lloc_params_get(src, d->id, &v) == LLOC_OK) {
        lloc_params_poke(dst, d, &v);
    }
}

bool lloc_params_same(const lloc_config_t *a, const lloc_config_t *b, const lloc_param_desc_t *d)
{
    lloc_param_value_t va;
    lloc_param_value_t vb;
    (void)memset(&va, 0, sizeof va);
    (void)memset(&vb, 0, sizeof vb);
    if (d == NULL || lloc_params_get(a, d->id, &va) != LLOC_OK || lloc_params_get(b, d->id, &vb) != LLOC_OK) {
        return false;
    }
    switch (d->type) {
    case LLOC_PARAM_REAL: return lloc_rop_eq(va.v.r, vb.v.r);
    case LLOC_PARAM_I8: return va.v.i32 == vb.v.i32;
    default: return va.v.u32 == vb.v.u32;
    }
}

lloc_status_t lloc_params_set(lloc_config_t *cfg, uint16_t id, const lloc_param_value_t *value,
                              const char **bad_field)
{
    if (bad_field != NULL) {
        *bad_field = NULL;
    }
    if (cfg == NULL || value == NULL) {
        return LLOC_ERR_ARG;
    }
    const lloc_param_desc_t *d = lloc_params_by_id(id);
    if (d == NULL) {
        return LLOC_ERR_NOT_FOUND;
    }
    const lloc_status_t st = lloc_params_check(d, value);
    if (st != LLOC_OK) {
        if (bad_field != NULL && st != LLOC_ERR_ARG) {
            *bad_field = d->name;
        }
        return st;
    }
    /* the whole candidate is validated, so cross-field rules hold after every single set */
    lloc_config_t cand = *cfg;
    lloc_params_poke(&cand, d, value);
    return lloc_config_apply(cfg, &cand, bad_field);
}

/* From the table's defaults, not lloc_config_default: the rows cover every field (test_params),
 * so this writes the same values, and the images that reset through here (the app, the store) link
 * one copy of the defaults (the table's) instead of the modules' default functions as well. */
void lloc_params_reset(lloc_config_t *cfg)
{
    if (cfg != NULL) {
        (void)memset(cfg, 0, sizeof *cfg);  /* the padding, and a field no row has (none: test_params) */
        for (size_t i = 0; i < PRV_COUNT; ++i) {
            lloc_param_value_t v;
            v.type = prv_table[i].type;
            v.v = prv_table[i].def;
            lloc_params_poke(cfg, &prv_table[i], &v);
        }
    }
}
