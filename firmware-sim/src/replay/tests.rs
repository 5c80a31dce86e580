use super::*;

fn camera() -> Camera {
    let mut c = Camera::pinhole(8, 6, 7.0, 7.5, 3.5, 2.5);
    c.distortion = Distortion::RadTan {
        k1: -0.28,
        k2: 0.07,
        p1: 1e-4,
        p2: -2e-5,
        k3: 0.0,
    };
    c
}

fn pixels(i: u32) -> std::vec::Vec<u8> {
    (0..48u32).map(|p| (p * 5 + i * 17) as u8).collect()
}

fn replay(frames: u32) -> std::vec::Vec<u8> {
    let mut w = ReplayWriter::new(std::vec::Vec::new(), &camera(), frames).unwrap();
    for i in 0..frames {
        let gt = (i % 2 == 0).then(|| {
            Se3::new(
                So3::exp(&Vec3::new(0.01 * i as f64, 0.0, 0.2)),
                Vec3::new(i as f64, -1.0, 0.5),
            )
        });
        w.write_frame(0.05 * i as f64, gt.as_ref(), &pixels(i))
            .unwrap();
    }
    w.finish().unwrap()
}

/// Read all frames; the error if any.
/// Frames read, or the error, with the buffered reader; the in-place
/// reader must give exactly the same on every input.
fn read_all(data: &[u8]) -> Result<u32, Error> {
    let buffered = read_all_buffered(data);
    assert_eq!(read_all_in_place(data), buffered, "in-place reader differs");
    buffered
}

fn read_all_buffered(data: &[u8]) -> Result<u32, Error> {
    let mut r = ReplayReader::open(SliceSource::new(data))?;
    let mut buf = std::vec![0u8; r.header().frame_record_capacity()];
    let mut n = 0;
    while let Some(f) = r.next_frame(&mut buf)? {
        assert_eq!(f.pixels, &pixels(f.index)[..]);
        n += 1;
    }
    Ok(n)
}

fn read_all_in_place(data: &[u8]) -> Result<u32, Error> {
    let mut r = ReplayReader::open(SliceSource::new(data))?;
    let capacity = r.header().frame_record_capacity();
    let mut px = std::vec![0u8; r.header().frame_pixels() as usize];
    let mut n = 0;
    while let Some(h) = r.next_frame_in_place(&mut px, capacity)? {
        assert_eq!(px, pixels(h.index));
        n += 1;
    }
    Ok(n)
}

#[test]
fn round_trip() {
    let data = replay(5);
    let mut r = ReplayReader::open(SliceSource::new(&data)).unwrap();
    assert_eq!(r.camera().unwrap(), camera());
    assert_eq!(r.header().frame_count, 5);
    let mut buf = std::vec![0u8; r.header().frame_record_capacity()];
    for i in 0..5 {
        let f = r.next_frame(&mut buf).unwrap().unwrap();
        assert_eq!(f.index, i);
        assert_eq!(f.timestamp, 0.05 * i as f64);
        assert_eq!(f.gt_pose.is_some(), i % 2 == 0);
        if let Some(p) = f.gt_se3() {
            assert!((p.translation.x - i as f64).abs() < 1e-15);
        }
    }
    assert!(r.next_frame(&mut buf).unwrap().is_none());
    // the per-frame capacity bound is tight enough to be useful
    assert!(data.len() < 5 * 48 + 5 * (FRAME_PAYLOAD_OVERHEAD + RECORD_OVERHEAD) + 128);
}

#[test]
fn bad_magic_and_version() {
    let mut data = replay(1);
    data[0] = b'X';
    assert_eq!(read_all(&data), Err(Error::BadMagic));
    let mut data = replay(1);
    data[8] = 9;
    assert_eq!(read_all(&data), Err(Error::UnsupportedVersion { found: 9 }));
}

#[test]
fn every_truncation_is_a_typed_error() {
    let data = replay(3);
    for cut in 0..data.len() {
        match read_all(&data[..cut]) {
            Err(Error::Truncated { .. }) => {}
            other => panic!("cut at {cut}: {other:?}"),
        }
    }
    assert_eq!(read_all(&data), Ok(3));
}

#[test]
fn every_bit_flip_is_detected() {
    let data = replay(2);
    for i in 0..data.len() {
        let mut bad = data.clone();
        bad[i] ^= 0x10;
        // length fields may turn into truncation or oversize; payload and
        // CRC flips must be checksum errors; never Ok, never a panic
        let r = read_all(&bad);
        assert!(r.is_err(), "flip at {i} went unnoticed");
        if i >= 14 && matches!(r, Err(Error::Malformed { .. })) {
            panic!("flip at {i} passed the CRC: {r:?}");
        }
    }
}

#[test]
fn wrong_frame_size() {
    // a frame of 47 pixels in an 8x6 replay, with a valid CRC
    let mut data = replay(0);
    // patch the frame count to 1 by rewriting the header
    let header = ReplayHeader {
        camera: CameraRecord::from(&camera()),
        frame_count: 1,
    };
    data.truncate(10);
    let mut buf = [0u8; 256];
    let n = encode_record(&header, &mut buf).unwrap();
    data.extend_from_slice(&buf[..n]);
    let px = [7u8; 47];
    let frame = Frame {
        index: 0,
        timestamp: 0.0,
        gt_pose: None,
        pixels: &px,
    };
    let n = encode_record(&frame, &mut buf).unwrap();
    data.extend_from_slice(&buf[..n]);
    assert_eq!(
        read_all(&data),
        Err(Error::FrameSize {
            frame: 0,
            expected: 48,
            found: 47
        })
    );
    // the writer refuses it too
    let mut w = ReplayWriter::new(std::vec::Vec::new(), &camera(), 1).unwrap();
    assert!(matches!(
        w.write_frame(0.0, None, &px),
        Err(Error::FrameSize { .. })
    ));
    // a buffer too small for the frame (a firmware built for smaller frames)
    let data = replay(1);
    let mut r = ReplayReader::open(SliceSource::new(&data)).unwrap();
    let mut small = [0u8; 40];
    assert!(matches!(
        r.next_frame(&mut small),
        Err(Error::FrameTooLarge {
            record: 1,
            capacity: 40,
            ..
        })
    ));
}

/// A replay of `header` then `frames`, each a record with a valid CRC.
fn assemble<T: Serialize>(header: &ReplayHeader, frames: &[T]) -> std::vec::Vec<u8> {
    let mut data = MAGIC.to_vec();
    data.extend_from_slice(&VERSION.to_le_bytes());
    let mut buf = [0u8; 512];
    let n = encode_record(header, &mut buf).unwrap();
    data.extend_from_slice(&buf[..n]);
    for f in frames {
        let n = encode_record(f, &mut buf).unwrap();
        data.extend_from_slice(&buf[..n]);
    }
    data
}

fn header(frame_count: u32) -> ReplayHeader {
    ReplayHeader {
        camera: CameraRecord::from(&camera()),
        frame_count,
    }
}

fn frame(index: u32, timestamp: f64, gt_pose: Option<[f64; 7]>, px: &[u8]) -> Frame<'_> {
    Frame {
        index,
        timestamp,
        gt_pose,
        pixels: px,
    }
}

#[test]
fn trailing_bytes_after_the_last_frame_are_an_error() {
    let mut data = replay(2);
    data.extend_from_slice(b"junk");
    assert_eq!(read_all(&data), Err(Error::TrailingBytes { record: 3 }));
    let mut data = replay(2);
    data.push(0);
    assert_eq!(read_all(&data), Err(Error::TrailingBytes { record: 3 }));
}

#[test]
fn header_frame_count_below_the_frames_present_is_an_error() {
    // three frames on file, the header says two: the third must not be
    // dropped without a word
    let px: std::vec::Vec<_> = (0..3).map(pixels).collect();
    let frames: std::vec::Vec<_> = (0..3)
        .map(|i| frame(i, i as f64, None, &px[i as usize]))
        .collect();
    let data = assemble(&header(2), &frames);
    assert_eq!(read_all(&data), Err(Error::TrailingBytes { record: 3 }));
    assert_eq!(read_all(&assemble(&header(3), &frames)), Ok(3));
}

#[test]
fn extra_bytes_inside_a_record_are_malformed() {
    // a frame payload with one byte more than its value, valid CRC
    let px = pixels(0);
    let mut payload = postcard::to_allocvec(&frame(0, 0.0, None, &px)).unwrap();
    payload.push(0xAA);
    let mut data = assemble::<Frame>(&header(1), &[]);
    data.extend_from_slice(&(payload.len() as u32).to_le_bytes());
    data.extend_from_slice(&payload);
    data.extend_from_slice(&crc32(&payload).to_le_bytes());
    assert_eq!(read_all(&data), Err(Error::Malformed { record: 1 }));
    // the same for the header record
    let mut hp = postcard::to_allocvec(&header(0)).unwrap();
    hp.push(0);
    let mut data = MAGIC.to_vec();
    data.extend_from_slice(&VERSION.to_le_bytes());
    data.extend_from_slice(&(hp.len() as u32).to_le_bytes());
    data.extend_from_slice(&hp);
    data.extend_from_slice(&crc32(&hp).to_le_bytes());
    assert_eq!(read_all(&data).err(), Some(Error::Malformed { record: 0 }));
}

#[test]
fn nan_and_decreasing_timestamps_are_rejected() {
    let (a, b) = (pixels(0), pixels(1));
    for (t0, t1) in [
        (0.0, f64::NAN),
        (1.0, 0.5),
        (1.0, 1.0),
        (f64::INFINITY, 2.0),
    ] {
        let bad = if t0.is_finite() { 1 } else { 0 };
        let data = assemble(
            &header(2),
            &[frame(0, t0, None, &a), frame(1, t1, None, &b)],
        );
        assert_eq!(
            read_all(&data),
            Err(Error::Timestamp { frame: bad }),
            "{t0} {t1}"
        );
        let mut w = ReplayWriter::new(std::vec::Vec::new(), &camera(), 2).unwrap();
        let r = w
            .write_frame(t0, None, &a)
            .and_then(|()| w.write_frame(t1, None, &b));
        assert_eq!(r, Err(Error::Timestamp { frame: bad }), "writer, {t0} {t1}");
    }
}

#[test]
fn non_unit_or_non_finite_ground_truth_is_rejected() {
    let px = pixels(0);
    for pose in [
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 2.0],
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0],
        [0.0, 0.0, 0.0, 0.1, 0.0, 0.0, 1.0],
    ] {
        let data = assemble(&header(1), &[frame(0, 0.0, Some(pose), &px)]);
        assert_eq!(
            read_all(&data),
            Err(Error::GroundTruth { frame: 0 }),
            "{pose:?}"
        );
    }
    let unit = [1.0, 2.0, 3.0, 0.0, 0.6, 0.0, 0.8];
    let data = assemble(&header(1), &[frame(0, 0.0, Some(unit), &px)]);
    assert_eq!(read_all(&data), Ok(1));
}

#[test]
fn absurd_calibrations_are_rejected() {
    let mut c = camera();
    c.fx = 1e300;
    let r = ReplayWriter::new(std::vec::Vec::new(), &c, 1).unwrap_err();
    assert!(matches!(r, Error::InvalidCamera { .. }), "{r:?}");
    let mut c = camera();
    c.distortion = Distortion::RadTan {
        k1: 1e10,
        k2: 0.0,
        p1: 0.0,
        p2: 0.0,
        k3: 0.0,
    };
    // on file (the writer refuses it too)
    let h = ReplayHeader {
        camera: CameraRecord::from(&c),
        frame_count: 0,
    };
    assert_eq!(
        read_all(&assemble::<Frame>(&h, &[])),
        Err(Error::InvalidCamera {
            reason: "distortion coefficient beyond +-10"
        })
    );
    for (fx, cx, w) in [(0.0, 3.5, 8), (7.0, 1e9, 8), (7.0, 3.5, 100_000)] {
        let mut c = camera();
        (c.fx, c.cx, c.width) = (fx, cx, w);
        assert!(camera_fault(&c).is_some(), "{c:?}");
    }
    assert_eq!(camera_fault(&camera()), None);
}

#[test]
fn max_frames_in_bounds_the_frame_count() {
    let data = replay(4);
    let r = ReplayReader::open(SliceSource::new(&data)).unwrap();
    assert!(r.header().max_frames_in(data.len()) >= 4);
    assert!(r.header().max_frames_in(data.len()) < 8);
}

#[test]
fn k3_distortion_round_trips() {
    // TUM freiburg1 (k3 = 1.1633): the 5-coefficient record
    let mut c = Camera::pinhole(8, 6, 6.5, 6.5, 3.98, 3.19);
    c.distortion = Distortion::RadTan {
        k1: 0.2624,
        k2: -0.9531,
        p1: -0.0054,
        p2: 0.0026,
        k3: 1.1633,
    };
    assert!(matches!(
        CameraRecord::from(&c).distortion,
        DistortionRecord::RadTan5(_)
    ));
    let mut w = ReplayWriter::new(std::vec::Vec::new(), &c, 1).unwrap();
    w.write_frame(0.0, None, &pixels(0)).unwrap();
    let data = w.finish().unwrap();
    let r = ReplayReader::open(SliceSource::new(&data)).unwrap();
    assert_eq!(r.camera().unwrap(), c);
    // k3 = 0 keeps the 4-coefficient record (old replays' bytes)
    assert!(matches!(
        CameraRecord::from(&camera()).distortion,
        DistortionRecord::RadTan(_)
    ));
}

#[test]
fn invalid_camera_rejected() {
    let mut c = camera();
    c.fx = f64::NAN;
    assert_eq!(
        ReplayWriter::new(std::vec::Vec::new(), &c, 1).unwrap_err(),
        Error::InvalidCamera {
            reason: "non-finite value"
        }
    );
}
