//! One replay, one shipped agent blob, three runs of the onboard code: the
//! host firmware loop (`firmware_sim::host`), `rlvo run --policy BLOB`'s
//! code path (`host_train::runner::run_vo` with
//! `host_train::agent_policy::AgentPolicy` over the replay's frames), and
//! the Cortex-M7 image on QEMU (the int8 blob; skipped when the image or
//! QEMU is missing, unless `RLVO_REQUIRE_QEMU=1`). All three must give
//! bit-identical poses, stages and decisions (see `firmware_parity.rs` for
//! why bit identity holds across x86_64 and thumbv7em).

mod common;

use std::time::Duration;

use agent_core::{Action, Quantisation};
use firmware_sim::host::run_host_sized;
use firmware_sim::telemetry::{decode_stream, Telemetry};
use host_train::agent_policy::AgentPolicy;
use host_train::replay_frames::ReplayFrames;
use host_train::runner::{run_vo, DecisionPolicy, RunOutput};
use vo_core::report::FrameReport;
use vo_core::{Decisions, Stage};

/// The agent, logging every decision it takes.
struct Logged {
    inner: AgentPolicy,
    decisions: Vec<Decisions>,
}

impl DecisionPolicy for Logged {
    fn decide(&mut self, tracked: &FrameReport) -> Decisions {
        let d = self.inner.decide(tracked);
        self.decisions.push(d);
        d
    }
    fn name(&self) -> String {
        self.inner.name()
    }
}

/// `rlvo run`'s code path over `replay` with `blob`.
fn runner(replay: &[u8], blob: &[u8]) -> (RunOutput, Vec<Decisions>) {
    let frames = ReplayFrames::from_bytes(replay, "synthetic").unwrap();
    let mut policy = Logged {
        inner: AgentPolicy::from_blob(blob, "shipped").unwrap(),
        decisions: Vec::new(),
    };
    // the onboard loop's configuration: the defaults sized for the frames
    let config = firmware_sim::host::replay_config(replay).unwrap();
    let out = run_vo(&frames, config, &mut policy, None, false).unwrap();
    (out, policy.decisions)
}

/// Assert that the telemetry of a firmware loop and a runner output agree
/// bit for bit: per-frame stage, keyframe, grid cell, tracked count; every
/// agent decision; every tracked pose's f64 bits.
fn assert_same(
    telemetry: &[Telemetry],
    run: &(RunOutput, Vec<Decisions>),
    grid: &[u16; agent_core::dims::N_GRID],
) {
    let (out, decisions) = run;
    assert_eq!(telemetry.len(), out.rows.len());
    for (t, r) in telemetry.iter().zip(&out.rows) {
        assert_eq!(t.frame as usize, r.frame);
        assert_eq!(
            (t.stage, t.keyframe, t.grid_cell_px, t.tracked),
            (r.stage, r.keyframe, r.grid_cell_px, r.tracked),
            "frame {}",
            r.frame
        );
    }
    let fw_decisions: Vec<Decisions> = telemetry
        .iter()
        .filter_map(|t| t.action)
        .map(|(k, g)| {
            Action {
                keyframe: k as usize,
                grid: g as usize,
            }
            .decisions(grid)
        })
        .collect();
    assert_eq!(&fw_decisions, decisions, "agent decisions");
    let tracked: Vec<[u64; 7]> = telemetry
        .iter()
        .filter(|t| t.stage == Stage::Tracking)
        .map(|t| t.pose.map(f64::to_bits))
        .collect();
    let poses: Vec<[u64; 7]> = out
        .trajectory
        .poses
        .iter()
        .map(|p| p.to_array7().map(f64::to_bits))
        .collect();
    assert_eq!(tracked, poses, "tracked poses (f64 bits)");
}

fn grid_table(blob: &[u8]) -> [u16; agent_core::dims::N_GRID] {
    agent_core::blob::read_header(blob).unwrap().grid_cell_px
}

#[test]
fn host_loop_and_rlvo_run_agree_bit_for_bit() {
    let replay = common::synthetic_replay(320, 240, 24);
    for (kind, quant) in [("f32", Quantisation::F32), ("int8", Quantisation::Int8)] {
        let blob = common::shipped_blob(kind);
        assert_eq!(
            agent_core::blob::read_header(&blob).unwrap().quantisation,
            quant
        );
        // the header is readable from a prefix (what the firmware checks
        // when a blob does not fit its buffer)
        assert_eq!(
            firmware_sim::firmware::peek_quantisation(&blob[..400]),
            Some(quant)
        );
        let host = run_host_sized(&replay, &blob).unwrap();
        assert!(host.totals.agent_steps >= 15, "{kind}: {:?}", host.totals);
        assert!(host.totals.tracking >= 18, "{kind}: {:?}", host.totals);
        let run = runner(&replay, &blob);
        assert_eq!(run.1.len(), host.totals.agent_steps as usize);
        assert_same(
            &decode_stream(&host.telemetry).unwrap(),
            &run,
            &grid_table(&blob),
        );
        println!("{kind}: {:?}", host.totals);
    }
}

#[test]
fn qemu_int8_firmware_matches_host_loop_and_rlvo_run() {
    let Some(elf) = common::firmware_elf() else {
        return;
    };
    let replay = common::synthetic_replay(320, 240, 24);
    let blob = common::shipped_blob("int8");
    let host = run_host_sized(&replay, &blob).unwrap();
    let (rp, bp, tp) = common::qemu_inputs("agent_parity", &replay, &blob);
    let qemu = common::run_qemu(&elf, &[&rp, &bp, &tp], Duration::from_secs(400));
    assert_eq!(qemu.code, 0, "firmware failed:\n{}", qemu.stdout);
    println!("{}", qemu.stdout);
    let fw = std::fs::read(&tp).unwrap();
    assert_eq!(fw, host.telemetry, "QEMU vs host loop telemetry bytes");
    let telemetry = decode_stream(&fw).unwrap();
    assert!(telemetry.iter().filter(|t| t.action.is_some()).count() >= 15);
    assert_same(&telemetry, &runner(&replay, &blob), &grid_table(&blob));

    // the int8 image refuses an f32 blob with a typed error
    let f32_path = common::scratch("agent_parity").join("f32.postcard");
    std::fs::write(&f32_path, common::shipped_blob("f32")).unwrap();
    let run = common::run_qemu(&elf, &[&rp, &f32_path], Duration::from_secs(60));
    assert_eq!(run.code, 1, "{}", run.stdout);
    assert_eq!(
        run.error_line(),
        Some(
            format!(
                "{:?}",
                firmware_sim::Error::Blob(agent_core::Error::WrongQuantisation)
            )
            .as_str()
        )
    );
}
