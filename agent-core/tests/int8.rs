//! The int8 path: action agreement with f32, blob round trip and errors.

mod common;

use agent_core::blob::F32_BLOB_MAX_LEN;
use agent_core::int8::INT8_BLOB_MAX_LEN;
use agent_core::observation::Observation;
use agent_core::synthetic::random_observation;
use agent_core::*;
use common::*;

struct Setup {
    folded: Box<FoldedF32>,
    int8: Box<ModelInt8>,
}

fn setup(seed: u64) -> Setup {
    setup_with(seed, false)
}

/// Calibrates on 2,000 synthetic observations; `gptq` picks GPTQ rounding.
fn setup_with(seed: u64, gptq: bool) -> Setup {
    let m = model(seed);
    let mut folded = Box::new(FoldedF32::zeroed());
    folded.fold_from(&m);
    let mut scratch = Box::new(Scratch::<180>::new());
    let mut rng = Pcg32::with_stream(seed, 100);
    let calib: Vec<Observation> = (0..2000).map(|_| random_observation(&mut rng)).collect();
    let cal = calibrate(&folded, &calib, &mut scratch).expect("calibrate");
    assert_eq!(cal.count, 2000);
    let mut int8 = Box::new(ModelInt8::zeroed());
    let hess = gptq.then(|| {
        let mut h = Box::new(Hessians::zeroed());
        h.record(&folded, &calib, &mut scratch);
        h.factorise().expect("factorise");
        h
    });
    quantize_int8(&folded, &m.header, &cal, hess.as_deref(), &mut int8).expect("quantise");
    Setup { folded, int8 }
}

/// Agreement of int8 with f32 on 10,000 realistic synthetic tracking
/// observations (0..=180 keypoints), disjoint from the calibration set.
#[test]
fn int8_agrees_with_f32_on_10k_synthetic_observations() {
    big_stack(|| {
        for (seed, gptq) in [(41u64, false), (42, false), (42, true)] {
            let s = setup_with(seed, gptq);
            let mut scratch = Box::new(Scratch::<180>::new());
            let mut rng = Pcg32::with_stream(seed, 200);
            let n = 10_000;
            let (mut same, mut same_kf, mut same_grid) = (0, 0, 0);
            let (mut max_err, mut sum_err) = (0.0f32, 0.0f64);
            for _ in 0..n {
                let obs: Observation = random_observation(&mut rng);
                let a = s.folded.logits(&obs, &mut scratch);
                let b = s.int8.logits(&obs, &mut scratch);
                let (x, y) = (Action::argmax(&a), Action::argmax(&b));
                same += usize::from(x == y);
                same_kf += usize::from(x.keyframe == y.keyframe);
                same_grid += usize::from(x.grid == y.grid);
                for (p, q) in a.iter().zip(b) {
                    let e = (p - q).abs();
                    max_err = max_err.max(e);
                    sum_err += f64::from(e);
                }
            }
            let rate = same as f64 / n as f64;
            println!(
                "seed {seed} gptq {gptq}: action agreement {:.2}% (keyframe {:.2}%, grid {:.2}%), logit error max {max_err:.4} mean {:.5}",
                100.0 * rate,
                100.0 * same_kf as f64 / n as f64,
                100.0 * same_grid as f64 / n as f64,
                sum_err / (7.0 * n as f64)
            );
            assert!(rate >= 0.99, "agreement {rate}");
        }
    });
}

#[test]
fn int8_blob_round_trip_is_exact_and_small() {
    big_stack(|| {
        let s = setup(43);
        let mut buf = vec![0u8; INT8_BLOB_MAX_LEN];
        let n = encode_int8(&s.int8, &mut buf).expect("encode");
        println!("int8 blob: {n} bytes ({:.1} KiB)", n as f64 / 1024.0);
        assert!(n <= 200 * 1024);
        let mut back = Box::new(ModelInt8::zeroed());
        decode_int8(&buf[..n], &mut back).expect("decode");
        assert_eq!(*back, *s.int8);
        let mut again = vec![0u8; INT8_BLOB_MAX_LEN];
        let m = encode_int8(&back, &mut again).expect("re-encode");
        assert_eq!(&again[..m], &buf[..n]);
    });
}

#[test]
fn int8_blob_errors() {
    big_stack(|| {
        let s = setup(44);
        let mut buf = vec![0u8; INT8_BLOB_MAX_LEN];
        let n = encode_int8(&s.int8, &mut buf).expect("encode");
        let blob = buf[..n].to_vec();
        let mut m = Box::new(ModelInt8::zeroed());
        // An f32 blob is refused by the int8 decoder and vice versa.
        let f = model(44);
        let mut fb = vec![0u8; F32_BLOB_MAX_LEN];
        let fl = encode_f32(&f.params(), &f.header, &mut fb).expect("f32 encode");
        assert_eq!(
            decode_int8(&fb[..fl], &mut m).err(),
            Some(Error::WrongQuantisation)
        );
        let mut fm = Box::new(ModelF32::zeroed());
        assert_eq!(
            decode_f32(&blob, &mut fm).err(),
            Some(Error::WrongQuantisation)
        );
        // The common checks.
        let mut b = blob.clone();
        b[1] = b'X';
        assert_eq!(decode_int8(&b, &mut m).err(), Some(Error::BadMagic));
        let mut b = blob.clone();
        b[5] = 1;
        assert_eq!(
            decode_int8(&b, &mut m).err(),
            Some(Error::UnsupportedVersion(257))
        );
        assert_eq!(
            decode_int8(&blob[..n - 1], &mut m).err(),
            Some(Error::Truncated)
        );
        let mut b = blob.clone();
        b[n / 2] ^= 1;
        assert_eq!(decode_int8(&b, &mut m).err(), Some(Error::CrcMismatch));
        let mut h = s.int8.params.header;
        h.dims.d_model = 32;
        assert_eq!(
            decode_int8(&with_header(&blob, &h), &mut m).err(),
            Some(Error::DimensionMismatch)
        );
        // Non-finite and non-positive scales (mul3 is the second-last tensor).
        let mut p = payload(&blob);
        let at = p.len() - 4 * 7 - 1 - 4 * 7;
        p[at..at + 4].copy_from_slice(&f32::NAN.to_le_bytes());
        assert_eq!(decode_int8(&wrap(&p), &mut m).err(), Some(Error::NonFinite));
        let mut p = payload(&blob);
        p[at..at + 4].copy_from_slice(&(-1.0f32).to_le_bytes());
        assert_eq!(
            decode_int8(&wrap(&p), &mut m).err(),
            Some(Error::InvalidValue)
        );
        let mut p = payload(&blob);
        p.pop();
        assert_eq!(decode_int8(&wrap(&p), &mut m).err(), Some(Error::Malformed));
    });
}

#[test]
fn calibration_needs_data() {
    big_stack(|| {
        let s = setup(45);
        let mut scratch = Box::new(Scratch::<180>::new());
        let none: Vec<Observation> = Vec::new();
        assert_eq!(
            calibrate(&s.folded, &none, &mut scratch).err(),
            Some(Error::NoCalibrationData)
        );
    });
}

#[test]
fn int8_zero_keypoints() {
    big_stack(|| {
        let s = setup(46);
        let mut scratch = Box::new(Scratch::<180>::new());
        let mut rng = Pcg32::with_stream(46, 0);
        let obs: Observation = agent_core::synthetic::tracking_observation(&mut rng, 0);
        let a = s.folded.logits(&obs, &mut scratch);
        let b = s.int8.logits(&obs, &mut scratch);
        assert_eq!(Action::argmax(&a), Action::argmax(&b));
        assert!(b.iter().all(|v| v.is_finite()));
    });
}

/// The view over the blob bytes (weights read in place) gives the decoded
/// model's logits bit for bit, and refuses every damaged blob with the
/// decoder's error.
#[test]
fn int8_view_equals_decoded_model() {
    big_stack(|| {
        let s = setup(47);
        let mut buf = vec![0u8; INT8_BLOB_MAX_LEN];
        let n = encode_int8(&s.int8, &mut buf).expect("encode");
        let blob = buf[..n].to_vec();
        let mut decoded = Box::new(ModelInt8::zeroed());
        decode_int8(&blob, &mut decoded).expect("decode");
        let mut params = Box::new(Int8Params::zeroed());
        let view = view_int8(&blob, &mut params).expect("view");
        assert_eq!(*view.params(), decoded.params);
        let mut scratch = Box::new(Scratch::<180>::new());
        let mut rng = Pcg32::with_stream(47, 300);
        for i in 0..2000 {
            let obs: Observation = if i % 10 == 0 {
                agent_core::synthetic::tracking_observation(&mut rng, 0)
            } else {
                random_observation(&mut rng)
            };
            let a = decoded.logits(&obs, &mut scratch);
            let b = view.logits(&obs, &mut scratch);
            assert_eq!(a.map(f32::to_bits), b.map(f32::to_bits), "observation {i}");
            assert_eq!(
                decoded.decide(&obs, &mut scratch),
                view.decide(&obs, &mut scratch)
            );
        }
        assert_eq!(Policy::grid_table(&*decoded), Policy::grid_table(&view));
        // damaged blobs: flipped bytes (headers, each tensor), cuts, extras
        let mut m = Box::new(ModelInt8::zeroed());
        let mut cases: Vec<Vec<u8>> = Vec::new();
        for at in (0..n).step_by(61).chain(n - 40..n) {
            let mut b = blob.clone();
            b[at] ^= 0x5A;
            cases.push(b);
        }
        for cut in (0..n).step_by(997).chain(n - 8..n) {
            cases.push(blob[..cut].to_vec());
        }
        let mut longer = blob.clone();
        longer.push(0);
        cases.push(longer);
        let mut p = payload(&blob);
        let at = p.len() - 4 * 7 - 1 - 4 * 7;
        p[at..at + 4].copy_from_slice(&(-1.0f32).to_le_bytes());
        cases.push(wrap(&p));
        let mut p = payload(&blob);
        p[at..at + 4].copy_from_slice(&f32::INFINITY.to_le_bytes());
        cases.push(wrap(&p));
        let mut p = payload(&blob);
        p.pop();
        cases.push(wrap(&p));
        for (i, b) in cases.iter().enumerate() {
            let want = decode_int8(b, &mut m).err();
            let mut params = Box::new(Int8Params::zeroed());
            let got = view_int8(b, &mut params).err();
            assert!(want.is_some(), "case {i} decodes");
            assert_eq!(got, want, "case {i}");
        }
    });
}
