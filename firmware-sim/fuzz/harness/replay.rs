//! The `replay` fuzz harness, shared by the cargo-fuzz target
//! (`fuzz_targets/replay.rs`) and the seed-corpus test
//! (`firmware-sim/tests/fuzz_seeds.rs`). The first input byte picks the
//! mode: even: the rest is a replay file as is (magic, version, lengths and
//! CRCs are checked first); odd: the rest is cut into records (a u16 length
//! before each) that get a valid magic, version, length prefix and CRC, so
//! the fuzzer reaches the header and frame decoding and the value checks.
//! The reader must end every input with frames or a typed error: no panic,
//! no hang, never more frames than the header announces, never a frame
//! that fails [`Frame::check`].

use agent_core::crc32;
use firmware_sim::replay::{Frame, ReplayReader, SliceSource, MAGIC, VERSION};

/// A replay made of the records in `rest` (see the module docs).
fn framed(mut rest: &[u8]) -> Vec<u8> {
    let mut out = MAGIC.to_vec();
    out.extend_from_slice(&VERSION.to_le_bytes());
    while let [a, b, tail @ ..] = rest {
        let n = usize::from(u16::from_le_bytes([*a, *b])).min(tail.len());
        let (payload, tail) = tail.split_at(n);
        out.extend_from_slice(&(n as u32).to_le_bytes());
        out.extend_from_slice(payload);
        out.extend_from_slice(&crc32(payload).to_le_bytes());
        rest = tail;
    }
    out
}

/// Read every frame of `bytes`.
fn read(bytes: &[u8]) {
    let Ok(mut reader) = ReplayReader::open(SliceSource::new(bytes)) else {
        return;
    };
    let header = *reader.header();
    assert!(reader.camera().is_ok(), "open accepted an invalid camera");
    // a reader holding the whole file sizes its buffer by what the file can
    // hold, never by the header alone
    let capacity = header.frame_record_capacity().min(bytes.len());
    let mut buf = vec![0u8; capacity];
    let mut frames = 0u32;
    let mut previous = None;
    let mut seen = Vec::new();
    loop {
        match reader.next_frame(&mut buf) {
            Ok(Some(frame)) => {
                frames += 1;
                assert!(frames <= header.frame_count, "more frames than the header");
                check_frame(&frame, previous);
                previous = Some(frame.timestamp);
                seen.push(Ok((frame.head(), frame.pixels.to_vec())));
            }
            Ok(None) => {
                assert_eq!(frames, header.frame_count, "ended early without an error");
                break;
            }
            Err(e) => {
                seen.push(Err(e));
                break;
            }
        }
    }
    // after the end or an error the reader stays stopped
    assert!(matches!(reader.next_frame(&mut buf), Ok(None)));
    assert!(header.max_frames_in(bytes.len()) >= frames);
    // the in-place reader (pixels straight into the caller's frame, as the
    // firmware loop reads them) gives the same frames and the same error
    let pixels = header.frame_pixels() as usize;
    if pixels <= bytes.len() {
        let Ok(mut reader) = ReplayReader::open(SliceSource::new(bytes)) else {
            panic!("the second open failed");
        };
        let mut px = vec![0u8; pixels];
        let mut again = Vec::new();
        loop {
            match reader.next_frame_in_place(&mut px, capacity) {
                Ok(Some(head)) => again.push(Ok((head, px.clone()))),
                Ok(None) => break,
                Err(e) => {
                    again.push(Err(e));
                    break;
                }
            }
        }
        assert_eq!(again, seen, "the in-place reader differs");
    }
}

fn check_frame(frame: &Frame<'_>, previous: Option<f64>) {
    assert!(frame.check(previous).is_ok());
    if frame.gt_pose.is_some() {
        assert!(
            frame.gt_se3().is_some(),
            "a checked pose is a valid rotation"
        );
    }
}

/// Run the harness on one input.
pub fn run(data: &[u8]) {
    let Some((&mode, rest)) = data.split_first() else {
        return;
    };
    if mode % 2 == 0 {
        read(rest);
    } else {
        read(&framed(rest));
    }
}
