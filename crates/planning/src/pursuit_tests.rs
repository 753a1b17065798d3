//! Hand-truth tests of the pure-pursuit twin (`pursuit.rs`); its agreement with the Python
//! original bit for bit is checked in `tests/test_pursuit_native.py`.

use super::*;
use std::f64::consts::FRAC_PI_4;

fn track(xy: &[[f64; 2]], leg_ends: &[usize]) -> Track {
    Track::new(TrackArrays::from_xy(xy.to_vec(), leg_ends.to_vec())).unwrap()
}

/// The x axis from 0 to 10 m, one leg.
fn straight() -> Track {
    track(&[[0.0, 0.0], [10.0, 0.0]], &[1])
}

fn at(x: f64, y: f64, yaw: f64, v_meas: f64) -> PursuitState {
    PursuitState {
        x,
        y,
        yaw,
        v_meas,
        ..PursuitState::default()
    }
}

fn act(tr: &Track, st: &PursuitState, leg: usize) -> [f64; 2] {
    pursuit_action(tr, st, leg, &PursuitConfig::default(), None)
}

#[test]
fn projection_onto_a_straight_track_clamps_at_its_ends() {
    let tr = straight();
    assert_eq!(tr.project(0, 3.0, 0.5), Some((3.0, 0.5)));
    assert_eq!(tr.project(0, -2.0, 0.0), Some((0.0, 2.0)));
    assert_eq!(tr.project(0, 12.0, 1.0), Some((10.0, 5f64.sqrt())));
    assert_eq!(tr.project(1, 0.0, 0.0), None);
}

#[test]
fn projection_finds_the_nearest_segment() {
    // (5, 2) is 1 m right of the middle of the second segment (s = 4 + 2).
    let tr = track(&[[0.0, 0.0], [4.0, 0.0], [4.0, 4.0]], &[2]);
    assert_eq!(tr.project(0, 5.0, 2.0), Some((6.0, 1.0)));
}

#[test]
fn projection_takes_the_first_of_equally_near_segments() {
    // A U-turn: (2, 1) is 1 m from the first and the last segment; the first wins (argmin).
    let tr = track(&[[0.0, 0.0], [4.0, 0.0], [4.0, 2.0], [0.0, 2.0]], &[3]);
    assert_eq!(tr.project(0, 2.0, 1.0), Some((2.0, 1.0)));
}

#[test]
fn projection_onto_an_empty_leg_is_the_distance_to_its_vertex() {
    let tr = track(&[[0.0, 0.0], [1.0, 0.0]], &[1, 1]);
    assert_eq!(tr.project(1, 1.0, 2.0), Some((1.0, 2.0)));
}

#[test]
fn lookahead_is_clamped_at_the_leg_end() {
    // Two legs along x, the first ending at x = 2; L = 0.5 + 0.5·1 = 1 m.
    let tr = track(&[[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [3.0, 0.0]], &[2, 3]);
    let cfg = PursuitConfig::default();
    assert_eq!(tr.lookahead(0, 1.8, 1.0, &cfg), Some((2.0, 0.0)));
    assert_eq!(tr.lookahead(1, 1.8, 1.0, &cfg), Some((2.8, 0.0)));
    assert_eq!(tr.lookahead(2, 1.8, 1.0, &cfg), None);
    // Straight at the clamped point, not the last leg: cruise speed, no turn.
    assert_eq!(act(&tr, &at(1.8, 0.0, 0.0, 1.0), 0), [1.5, 0.0]);
    // On the last leg the goal deceleration holds it to v_min + √(2·a·d), d = 0.5 m.
    let [v, w] = act(&tr, &at(2.5, 0.0, 0.0, 1.0), 1);
    assert_eq!(v, 0.3 + (2.0 * 0.4 * 0.5f64).sqrt());
    assert_eq!(w, 0.0);
}

#[test]
fn past_turn_in_place_it_stops_and_turns_towards_the_point() {
    let tr = straight();
    // Facing back along the track (yaw 3 rad): α = −3, ω = −min(ω_max, 2·3), rate limited
    // to w_meas − dw_max = −1 from rest.
    assert_eq!(act(&tr, &at(2.0, 0.0, 3.0, 0.0), 0), [0.0, -1.0]);
    let mut st = at(2.0, 0.0, 3.0, 0.0);
    st.w_meas = -1.5;
    assert_eq!(act(&tr, &st, 0), [0.0, -1.8]);
    // Mirrored: turning left.
    assert_eq!(act(&tr, &at(2.0, 0.0, -3.0, 0.0), 0), [0.0, 1.0]);
}

#[test]
fn rate_limits_hold_the_command_near_the_measured_velocities() {
    let tr = straight();
    // From rest: v_max 1.5 is limited to 0 + dv_max.
    assert_eq!(act(&tr, &at(0.0, 0.0, 0.0, 0.0), 0), [0.5, 0.0]);
    // Sliding backwards does not forbid a forward command: still up to 0 + dv_max.
    assert_eq!(act(&tr, &at(0.0, 0.0, 0.0, -0.3), 0), [0.5, 0.0]);
    // 0.5 m left of the track with a fixed 0.5 m lookahead: the point (0.5, 0) is at
    // α = −45°, κ = −2, so v = √(a_lat/|κ|) = √0.5 and ω = v·κ = −1.41, limited to
    // w_meas − dw_max = −1.
    let cfg = PursuitConfig {
        lookahead_time: 0.0,
        ..PursuitConfig::default()
    };
    assert!(FRAC_PI_4.to_degrees() < cfg.turn_in_place_deg);
    let [v, w] = pursuit_action(&tr, &at(0.0, 0.5, 0.0, 0.7), 0, &cfg, None);
    assert_eq!(v, 0.5f64.sqrt());
    assert_eq!(w, -1.0);
    // The same from rest: both rate limited, v to 0.5 and ω to −1.
    assert_eq!(act(&tr, &at(0.0, 0.5, 0.0, 0.0), 0), [0.5, -1.0]);
}

#[test]
fn at_the_lookahead_point_it_only_brakes() {
    // At the leg's end nothing is ahead (d² < 1e-8): v = 0, rate limited to 1 − 0.5.
    assert_eq!(act(&straight(), &at(10.0, 0.0, 0.0, 1.0), 0), [0.5, 0.0]);
}

#[test]
fn past_the_last_leg_the_action_is_zero() {
    assert_eq!(act(&straight(), &at(1.0, 0.0, 0.0, 1.0), 1), [0.0, 0.0]);
}

#[test]
fn terrain_ahead_and_tilt_slow_it_down() {
    let mut a = TrackArrays::from_xy(vec![[0.0, 0.0], [1.0, 0.0], [10.0, 0.0]], vec![2]);
    a.kappa[1] = 4.0; // v ≤ √(1/4)
    let tr = Track::new(a.clone()).unwrap();
    assert_eq!(act(&tr, &at(0.0, 0.0, 0.0, 1.0), 0), [0.5, 0.0]);
    a.kappa[1] = 0.0;
    a.slope[1] = 0.5; // v ≤ 1.5·(1 − 0.6·0.5)
    let tr = Track::new(a).unwrap();
    assert_eq!(
        act(&tr, &at(0.0, 0.0, 0.0, 1.0), 0),
        [1.5 * (1.0 - 0.6 * 0.5), 0.0]
    );
    // Roll at the reference tilt: 1.5·(1 − 0.6); nose-down pitch is left out.
    let tr = straight();
    let mut st = at(0.0, 0.0, 0.0, 1.0);
    st.roll = 25f64.to_radians();
    assert_eq!(act(&tr, &st, 0), [1.5 * (1.0 - 0.6), 0.0]);
    st.roll = 0.0;
    st.pitch = 0.5;
    assert_eq!(act(&tr, &st, 0), [1.5, 0.0]);
}

#[test]
fn interp_matches_numpy_at_its_edges() {
    let (xp, fp) = ([0.0, 1.0, 1.0, 2.0], [0.0, 10.0, 20.0, 30.0]);
    assert_eq!(interp(-1.0, &xp, &fp), 0.0);
    assert_eq!(interp(0.5, &xp, &fp), 5.0);
    assert_eq!(interp(1.0, &xp, &fp), 20.0); // the last of equal xp
    assert_eq!(interp(1.5, &xp, &fp), 25.0);
    assert_eq!(interp(2.0, &xp, &fp), 30.0);
    assert_eq!(interp(3.0, &xp, &fp), 30.0);
    assert!(interp(f64::NAN, &xp, &fp).is_nan());
    assert_eq!(interp(5.0, &[1.0], &[7.0]), 7.0);
}

#[test]
fn searchsorted_and_window_max_match_numpy() {
    let a = [0.0, 1.0, 1.0, 2.0];
    assert_eq!(searchsorted(&a, -1.0), 0);
    assert_eq!(searchsorted(&a, 1.0), 1);
    assert_eq!(searchsorted(&a, 1.5), 3);
    assert_eq!(searchsorted(&a, 5.0), 4);
    assert_eq!(searchsorted(&a, f64::NAN), 4);
    let v = [1.0, 5.0, 2.0, 3.0];
    assert_eq!(window_max(&v, 0, 0), 1.0);
    assert_eq!(window_max(&v, 1, 3), 5.0);
    assert_eq!(window_max(&v, 2, 100), 3.0);
    assert_eq!(window_max(&v, 9, 9), 3.0);
}

#[test]
fn bad_tracks_are_rejected() {
    let good = TrackArrays::from_xy(vec![[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]], vec![2]);
    assert!(Track::new(good.clone()).is_ok());
    let cases: [fn(&mut TrackArrays); 9] = [
        |a| a.xy.clear(),
        |a| a.s.truncate(2),
        |a| a.seg_len2.truncate(1),
        |a| a.leg_starts.push(0),
        |a| a.leg_ends[0] = 3,
        |a| a.xy[1][1] = f64::NAN,
        |a| a.crest[0] = f64::INFINITY,
        |a| a.s[2] = 0.5,
        |a| a.seg_len2[0] = 0.0,
    ];
    for (i, spoil) in cases.iter().enumerate() {
        let mut a = good.clone();
        spoil(&mut a);
        assert!(
            matches!(Track::new(a), Err(PursuitError::Track(_))),
            "case {i}"
        );
    }
}

#[test]
fn bad_configs_are_rejected() {
    assert!(PursuitConfig::default().validate().is_ok());
    let spoils: [fn(&mut PursuitConfig); 5] = [
        |c| c.v_max = f64::NAN,
        |c| c.max_lateral_accel = -1.0,
        |c| c.goal_decel = -0.1,
        |c| c.crest_ref_deg = 0.0,
        |c| c.action_low[1] = 3.0,
    ];
    for spoil in spoils {
        let mut c = PursuitConfig::default();
        spoil(&mut c);
        assert!(matches!(c.validate(), Err(PursuitError::Config(_))));
    }
}
