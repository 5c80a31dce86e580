//! The host firmware loop on the synthetic wall replay: it initialises from
//! the ground truth, tracks, lets the agent decide, follows the motion, and
//! is deterministic.

use firmware_sim::host::{random_policy_blob, run_host_sized, synthetic_wall_replay};
use firmware_sim::telemetry::decode_stream;
use vo_core::{Stage, Vec3};

#[test]
fn tracks_and_the_agent_decides() {
    let replay = synthetic_wall_replay(320, 240, 24).unwrap();
    let blob = random_policy_blob(11).unwrap();
    let run = run_host_sized(&replay, &blob).unwrap();
    let t = run.totals;
    for f in &run.frames {
        let mut s = String::new();
        firmware_sim::firmware::write_frame_line(&mut s, f, 1000).unwrap();
        println!("{s}");
    }
    assert_eq!(t.frames, 24);
    assert!(
        t.tracking >= 18,
        "tracking only {} of 24 frames: {t:?}",
        t.tracking
    );
    assert!(
        t.agent_steps >= 15,
        "the agent decided only {} frames",
        t.agent_steps
    );
    let telemetry = decode_stream(&run.telemetry).unwrap();
    assert_eq!(telemetry.len(), 24);
    for (a, b) in telemetry.iter().zip(&run.frames) {
        assert_eq!(*a, b.telemetry);
    }
    assert_eq!(telemetry.last().unwrap().stage, Stage::Tracking);
    // the trajectory matches the ground truth up to scale (the VO sets the
    // scale from the initial median depth): Sim(3)-align and check the residual
    let (mut est, mut gt) = (Vec::new(), Vec::new());
    for t in telemetry.iter().filter(|t| t.stage == Stage::Tracking) {
        est.push(Vec3::new(t.pose[0], t.pose[1], t.pose[2]));
        let i = t.frame as f64;
        gt.push(Vec3::new(0.05 * i, 0.005 * i, 0.01 * i));
    }
    let align = vo_core::umeyama(&est, &gt, true).unwrap();
    let sq: f64 = est
        .iter()
        .zip(&gt)
        .map(|(e, g)| (align.transform(e) - g).norm_squared())
        .sum();
    let rmse = (sq / est.len() as f64).sqrt();
    let length = 0.05 * 23.0;
    assert!(
        rmse < 0.02 * length,
        "ATE {rmse:.4} m over a {length} m path"
    );
    let again = run_host_sized(&replay, &blob).unwrap();
    assert_eq!(again.telemetry, run.telemetry, "two runs differ");
}
