//! Bad replays give typed errors on the host and on the QEMU firmware, never
//! a hang or a crash: wrong magic, wrong frame size, truncation, corruption.

mod common;

use std::time::Duration;

use firmware_sim::replay::{
    encode_record, CameraRecord, Frame, ReplayHeader, ReplayReader, SliceSource,
};
use firmware_sim::Error;
use vo_core::{Camera, Config};

/// Read all frames on the host; the first error.
fn host_read(data: &[u8]) -> Result<u32, Error> {
    let mut r = ReplayReader::open(SliceSource::new(data))?;
    let mut buf = vec![0u8; r.header().frame_record_capacity()];
    let mut n = 0;
    while r.next_frame(&mut buf)?.is_some() {
        n += 1;
    }
    Ok(n)
}

/// A hand-made 128x96 replay (valid CRCs) whose header claims
/// `frame_count` frames, followed by frames of `pixels[i]` pixels each.
fn hand_made_replay(frame_count: u32, pixels: &[usize]) -> Vec<u8> {
    let cam = Camera::pinhole(128, 96, 100.0, 100.0, 64.0, 48.0);
    let mut data = firmware_sim::replay::MAGIC.to_vec();
    data.extend_from_slice(&firmware_sim::replay::VERSION.to_le_bytes());
    let mut buf = vec![0u8; 128 * 96 + 256];
    let header = ReplayHeader {
        camera: CameraRecord::from(&cam),
        frame_count,
    };
    let n = encode_record(&header, &mut buf).unwrap();
    data.extend_from_slice(&buf[..n]);
    for (i, &pixels) in pixels.iter().enumerate() {
        let px = vec![100u8; pixels];
        let f = Frame {
            index: i as u32,
            timestamp: i as f64 * 0.1,
            gt_pose: None,
            pixels: &px,
        };
        let n = encode_record(&f, &mut buf).unwrap();
        data.extend_from_slice(&buf[..n]);
    }
    data
}

/// A replay whose header says 128x96 but whose second frame has 127x96
/// pixels (valid CRCs: the error must come from the size check).
fn wrong_frame_size_replay() -> Vec<u8> {
    hand_made_replay(3, &[128 * 96, 127 * 96, 128 * 96])
}

/// The bad inputs and the error each must give.
fn cases() -> Vec<(&'static str, Vec<u8>, Error)> {
    let good = common::synthetic_replay(128, 96, 4);
    let mut bad_magic = good.clone();
    bad_magic[3] = b'?';
    let truncated = good[..good.len() - 100].to_vec();
    let mut corrupt = good.clone();
    let mid = good.len() - 300;
    corrupt[mid] ^= 0x55;
    // a 400x300 frame does not fit the firmware's 320x240 buffer; on the host
    // the frame is fine, so that case is checked on QEMU only (below)
    vec![
        ("bad_magic", bad_magic, Error::BadMagic),
        ("truncated", truncated, Error::Truncated { record: 4 }),
        ("corrupt", corrupt, Error::Checksum { record: 4 }),
        (
            "wrong_size",
            wrong_frame_size_replay(),
            Error::FrameSize {
                frame: 1,
                expected: 128 * 96,
                found: 127 * 96,
            },
        ),
    ]
}

fn blob() -> Vec<u8> {
    // the shipped int8 blob: what the Cortex-M7 image runs
    common::shipped_blob("int8")
}

fn corrupt_blob() -> Vec<u8> {
    let mut b = blob();
    let mid = b.len() / 2;
    b[mid] ^= 0x01;
    b
}

#[test]
fn host_gives_typed_errors() {
    let good = common::synthetic_replay(128, 96, 4);
    assert_eq!(host_read(&good), Ok(4));
    for (name, data, expected) in cases() {
        assert_eq!(host_read(&data), Err(expected), "reader, case {name}");
        let run = firmware_sim::host::run_host(&data, &blob(), Config::default());
        assert_eq!(run.err(), Some(expected), "host loop, case {name}");
    }
    let run = firmware_sim::host::run_host(&good, &corrupt_blob(), Config::default());
    assert_eq!(
        run.err(),
        Some(Error::Blob(agent_core::Error::CrcMismatch)),
        "corrupt blob"
    );
    let run = firmware_sim::host::run_host(&good, &blob()[..1000], Config::default());
    assert_eq!(run.err(), Some(Error::Blob(agent_core::Error::Truncated)));
    // a frame larger than the firmware's frame buffer
    let big = common::synthetic_replay(400, 300, 1);
    assert_eq!(
        firmware_sim::host::run_host(&big, &blob(), Config::default()).err(),
        Some(Error::FrameSize {
            frame: 0,
            expected: 320 * 240,
            found: 400 * 300
        })
    );
}

/// A replay with a valid header CRC claiming `frame_count` frames, followed
/// by one real frame.
fn claimed_frames_replay(frame_count: u32) -> Vec<u8> {
    hand_made_replay(frame_count, &[128 * 96])
}

#[test]
fn header_frame_count_beyond_the_data_is_refused_before_allocating() {
    // 4,294,967,295 frames claimed: the host loop used to size its output
    // buffers from that (412 GB) and abort; now they are sized by what the
    // file can hold and the missing frame is a typed error, as on the firmware
    let huge = claimed_frames_replay(u32::MAX);
    let err = firmware_sim::host::run_host(&huge, &blob(), Config::default()).err();
    assert_eq!(err, Some(Error::Truncated { record: 2 }));
    assert_eq!(host_read(&huge), Err(Error::Truncated { record: 2 }));
    let (_, max) = {
        let r = ReplayReader::open(SliceSource::new(&huge)).unwrap();
        (r.header().frame_count, r.header().max_frames_in(huge.len()))
    };
    assert_eq!(max, 1);
    assert_eq!(
        firmware_sim::host::run_host(&claimed_frames_replay(2), &blob(), Config::default()).err(),
        Some(Error::Truncated { record: 2 })
    );
    assert_eq!(host_read(&claimed_frames_replay(1)), Ok(1));
}

#[test]
fn firmware_gives_the_same_typed_errors() {
    let Some(elf) = common::firmware_elf() else {
        return;
    };
    let dir = common::scratch("replay_errors");
    let good = dir.join("good.replay");
    let blob_path = dir.join("good.blob");
    std::fs::write(&good, common::synthetic_replay(128, 96, 4)).unwrap();
    std::fs::write(&blob_path, blob()).unwrap();
    let run = common::run_qemu(&elf, &[&good, &blob_path], Duration::from_secs(300));
    assert_eq!(
        run.code, 0,
        "good replay failed on the firmware:\n{}",
        run.stdout
    );
    assert!(run.stdout.contains("totals: frames=4"), "{}", run.stdout);

    let mut cases = cases();
    cases.push((
        "too_large",
        common::synthetic_replay(400, 300, 1),
        Error::FrameSize {
            frame: 0,
            expected: 320 * 240,
            found: 400 * 300,
        },
    ));
    cases.push(("missing_file", Vec::new(), Error::Io));
    for (name, data, expected) in cases {
        let path = dir.join(format!("{name}.replay"));
        if name == "missing_file" {
            let _ = std::fs::remove_file(&path);
        } else {
            std::fs::write(&path, &data).unwrap();
        }
        let run = common::run_qemu(&elf, &[&path, &blob_path], Duration::from_secs(300));
        assert_eq!(run.code, 1, "case {name}: exit code\n{}", run.stdout);
        assert_eq!(
            run.error_line(),
            Some(format!("{expected:?}").as_str()),
            "case {name}\n{}",
            run.stdout
        );
    }
    let bad_blob = dir.join("corrupt.blob");
    std::fs::write(&bad_blob, corrupt_blob()).unwrap();
    let run = common::run_qemu(&elf, &[&good, &bad_blob], Duration::from_secs(300));
    assert_eq!(run.code, 1, "{}", run.stdout);
    assert_eq!(
        run.error_line(),
        Some(format!("{:?}", Error::Blob(agent_core::Error::CrcMismatch)).as_str())
    );
}
