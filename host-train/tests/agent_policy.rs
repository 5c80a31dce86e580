//! The agent blob as a VO decision policy, and int8 derived from the shipped
//! f32 blob, on a short synthetic sequence (no dataset needed).

use host_train::agent_policy::{
    from_policy_arg, int8_from_f32_blob, record_observations, AgentPolicy,
};
use host_train::demo::{demo_sequence, DemoWorld};
use host_train::runner::{run_vo, DecisionPolicy, RenderedFrames};

const SHIPPED_F32: &str = "../models/agent_vo_f32.postcard";

fn shipped() -> Vec<u8> {
    std::fs::read(SHIPPED_F32).expect("the shipped f32 blob is in the repository")
}

/// The demo's validation-seed office sequence, rendered once.
fn room(frames: usize) -> RenderedFrames {
    RenderedFrames::new(&demo_sequence(DemoWorld::Office, frames).unwrap(), None).unwrap()
}

#[test]
fn f32_and_int8_blobs_drive_the_vo() {
    let f32_blob = shipped();
    let seq = room(60);
    let mut f32_policy = AgentPolicy::from_blob(&f32_blob, "shipped").unwrap();
    let obs = record_observations(
        &seq,
        0..60,
        vo_core::Config::default(),
        &mut f32_policy,
        false,
    )
    .unwrap();
    assert!(obs.len() > 20, "only {} agent steps recorded", obs.len());
    let (int8_blob, agree) = int8_from_f32_blob(&f32_blob, "shipped", &obs).unwrap();
    eprintln!("int8 vs f32 on {} room observations: {agree}", obs.len());
    assert!(agree.rate() >= 0.99, "{agree}");
    assert!(int8_blob.len() < f32_blob.len() / 4);

    for (blob, want_int8) in [(&f32_blob, false), (&int8_blob, true)] {
        let mut policy = AgentPolicy::from_blob(blob, "test").unwrap();
        assert_eq!(
            matches!(policy.model(), agent_core::LoadedModel::Int8(_)),
            want_int8
        );
        let out = run_vo(&seq, vo_core::Config::default(), &mut policy, None, false).unwrap();
        eprintln!(
            "{}: {} agent steps, tracked {}, keyframes {}",
            policy.name(),
            policy.steps,
            out.trajectory.len(),
            out.keyframes
        );
        assert!(policy.steps > 10);
        assert!(out.trajectory.len() > 20);
    }
}

#[test]
fn non_agent_steps_fall_back_to_the_heuristic() {
    let mut policy = AgentPolicy::from_blob(&shipped(), "test").unwrap();
    let report = vo_core::FrameReport::default();
    assert!(!report.is_agent_step());
    assert_eq!(policy.decide(&report), vo_core::Decisions::HEURISTIC);
    assert_eq!(policy.steps, 0);
}

#[test]
fn corrupt_blobs_are_clear_errors() {
    let good = shipped();
    let mut flipped = good.clone();
    let mid = flipped.len() / 2;
    flipped[mid] ^= 0x40;
    let cases: [(&[u8], &str); 3] = [
        (&flipped, "CRC32 mismatch"),
        (&good[..good.len() / 3], "truncated"),
        (b"not a blob at all", "bad magic"),
    ];
    for (bytes, want) in cases {
        let err = AgentPolicy::from_blob(bytes, "bad.postcard")
            .expect_err("corrupt blob accepted")
            .to_string();
        assert!(err.contains("bad.postcard") && err.contains(want), "{err}");
    }
    assert!(from_policy_arg("heuristic-svo").unwrap().is_none());
    let missing = from_policy_arg("no/such/agent.postcard").err().unwrap();
    assert!(missing.to_string().contains("agent.postcard"), "{missing}");
}
