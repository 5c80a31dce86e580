//! f32 blob: exact round trip and one test per decoding error.

mod common;

use agent_core::blob::{read_header, F32_BLOB_MAX_LEN, PREAMBLE_LEN};
use agent_core::{decode_f32, encode_f32, Error, ModelF32, Quantisation};
use common::*;

fn blob(seed: u64) -> (Box<ModelF32>, Vec<u8>) {
    let m = model(seed);
    let mut out = vec![0u8; F32_BLOB_MAX_LEN];
    let n = encode_f32(&m.params(), &m.header, &mut out).expect("encode");
    out.truncate(n);
    (m, out)
}

fn decode(bytes: &[u8]) -> Result<Box<ModelF32>, Error> {
    let mut m = Box::new(ModelF32::zeroed());
    decode_f32(bytes, &mut m).map(|_| m)
}

#[test]
fn round_trip_is_exact() {
    big_stack(|| {
        let (m, b) = blob(1);
        let back = decode(&b).expect("decode");
        assert_eq!(*back, *m);
        for (x, y) in back.params().tensors().iter().zip(m.params().tensors()) {
            assert!(x.iter().zip(y).all(|(a, b)| a.to_bits() == b.to_bits()));
        }
        let mut again = vec![0u8; F32_BLOB_MAX_LEN];
        let n = encode_f32(&back.params(), &back.header, &mut again).expect("re-encode");
        assert_eq!(&again[..n], &b[..]);
        assert_eq!(read_header(&b).expect("header"), m.header);
        assert!(b.len() <= F32_BLOB_MAX_LEN);
        println!("f32 blob: {} bytes", b.len());
    });
}

#[test]
fn bad_magic() {
    big_stack(|| {
        let (_, mut b) = blob(2);
        b[0] ^= 0xff;
        assert_eq!(decode(&b).err(), Some(Error::BadMagic));
        assert_eq!(decode(b"RLVX").err(), Some(Error::BadMagic));
        assert_eq!(
            decode(b"PNG\x89 and some more bytes").err(),
            Some(Error::BadMagic)
        );
    });
}

#[test]
fn unsupported_version() {
    big_stack(|| {
        let (_, mut b) = blob(3);
        b[4] = 2;
        assert_eq!(decode(&b).err(), Some(Error::UnsupportedVersion(2)));
    });
}

#[test]
fn truncated_anywhere() {
    big_stack(|| {
        let (_, b) = blob(4);
        assert_eq!(decode(&[]).err(), Some(Error::Truncated));
        for cut in [
            1,
            4,
            6,
            PREAMBLE_LEN,
            PREAMBLE_LEN + 1,
            b.len() / 2,
            b.len() - 4,
            b.len() - 1,
        ] {
            assert_eq!(
                decode(&b[..cut]).err(),
                Some(Error::Truncated),
                "cut at {cut}"
            );
        }
    });
}

#[test]
fn crc_mismatch() {
    big_stack(|| {
        let (_, b) = blob(5);
        for pos in [PREAMBLE_LEN, b.len() / 2, b.len() - 5, b.len() - 1] {
            let mut c = b.clone();
            c[pos] ^= 0x10;
            assert_eq!(decode(&c).err(), Some(Error::CrcMismatch), "flip at {pos}");
        }
    });
}

#[test]
fn dimension_mismatch() {
    big_stack(|| {
        let (m, b) = blob(6);
        let mut h = m.header;
        h.dims.hidden = 128;
        assert_eq!(
            decode(&with_header(&b, &h)).err(),
            Some(Error::DimensionMismatch)
        );
        let mut h = m.header;
        h.dims.n_heads = 8;
        assert_eq!(
            decode(&with_header(&b, &h)).err(),
            Some(Error::DimensionMismatch)
        );
        let mut h = m.header;
        h.dims.max_keypoints = 0;
        assert_eq!(
            decode(&with_header(&b, &h)).err(),
            Some(Error::DimensionMismatch)
        );
        // A different training capacity is fine.
        let mut h = m.header;
        h.dims.max_keypoints = 300;
        assert!(decode(&with_header(&b, &h)).is_ok());
    });
}

#[test]
fn wrong_quantisation() {
    big_stack(|| {
        let (m, b) = blob(7);
        let mut h = m.header;
        h.quantisation = Quantisation::Int8;
        assert_eq!(
            decode(&with_header(&b, &h)).err(),
            Some(Error::WrongQuantisation)
        );
    });
}

#[test]
fn non_finite_values() {
    big_stack(|| {
        let (m, b) = blob(8);
        // In a tensor: the first element of `enc_w` follows the header and
        // its 1-byte varint length (192).
        let mut p = payload(&b);
        let at = header_len(&b) + 2;
        p[at..at + 4].copy_from_slice(&f32::NAN.to_le_bytes());
        assert_eq!(decode(&wrap(&p)).err(), Some(Error::NonFinite));
        // In the last tensor (b3).
        let mut p = payload(&b);
        let at = p.len() - 4;
        p[at..].copy_from_slice(&f32::INFINITY.to_le_bytes());
        assert_eq!(decode(&wrap(&p)).err(), Some(Error::NonFinite));
        // In the header's normaliser.
        let mut h = m.header;
        h.normaliser.mean[3] = f32::NAN;
        assert_eq!(decode(&with_header(&b, &h)).err(), Some(Error::NonFinite));
        // Encoding refuses non-finite parameters too.
        let mut bad = m.clone();
        bad.w2[3][4] = f32::NEG_INFINITY;
        let mut out = vec![0u8; F32_BLOB_MAX_LEN];
        assert_eq!(
            encode_f32(&bad.params(), &bad.header, &mut out).err(),
            Some(Error::NonFinite)
        );
    });
}

#[test]
fn invalid_values() {
    big_stack(|| {
        let (m, b) = blob(9);
        let mut h = m.header;
        h.normaliser.var[0] = -1.0;
        assert_eq!(
            decode(&with_header(&b, &h)).err(),
            Some(Error::InvalidValue)
        );
        let mut h = m.header;
        h.layer_norm_eps = 0.0;
        assert_eq!(
            decode(&with_header(&b, &h)).err(),
            Some(Error::InvalidValue)
        );
        let mut h = m.header;
        h.grid_cell_px[2] = 0;
        assert_eq!(
            decode(&with_header(&b, &h)).err(),
            Some(Error::InvalidValue)
        );
    });
}

#[test]
fn bytes_after_the_crc_are_refused() {
    big_stack(|| {
        let (_, b) = blob(12);
        for extra in [&[0u8][..], b"garbage after the blob"] {
            let mut long = b.clone();
            long.extend_from_slice(extra);
            assert_eq!(decode(&long).err(), Some(Error::TrailingBytes));
            assert_eq!(read_header(&long).err(), Some(Error::TrailingBytes));
        }
        assert!(decode(&b).is_ok());
    });
}

#[test]
fn grid_sizes_the_vo_refuses_are_refused_by_the_blob_checks() {
    big_stack(|| {
        let (m, b) = blob(13);
        // 127 px is no VO grid size: it must fail here, not mid-run
        let mut h = m.header;
        h.grid_cell_px[4] = 127;
        assert_eq!(
            decode(&with_header(&b, &h)).err(),
            Some(Error::InvalidValue)
        );
        let mut out = vec![0u8; F32_BLOB_MAX_LEN];
        assert_eq!(
            encode_f32(&m.params(), &h, &mut out).err(),
            Some(Error::InvalidValue)
        );
    });
}

#[test]
fn malformed_payloads() {
    big_stack(|| {
        let (_, b) = blob(10);
        // Trailing byte after the last tensor.
        let mut p = payload(&b);
        p.push(0);
        assert_eq!(decode(&wrap(&p)).err(), Some(Error::Malformed));
        // A payload cut inside a tensor, with a matching CRC.
        let p = payload(&b);
        assert_eq!(
            decode(&wrap(&p[..p.len() - 3])).err(),
            Some(Error::Malformed)
        );
        // Tensor length prefix disagreeing with the header (192 -> 191).
        let mut p = payload(&b);
        let at = header_len(&b);
        assert_eq!(p[at], 0xC0);
        assert_eq!(p[at + 1], 0x01);
        p[at] = 0xBF;
        assert_eq!(decode(&wrap(&p)).err(), Some(Error::Malformed));
        // Garbage header.
        assert_eq!(decode(&wrap(&[0xff; 8])).err(), Some(Error::Malformed));
        assert_eq!(decode(&wrap(&[])).err(), Some(Error::Malformed));
    });
}

#[test]
fn buffer_errors() {
    big_stack(|| {
        let m = model(11);
        let mut small = vec![0u8; 1000];
        assert_eq!(
            encode_f32(&m.params(), &m.header, &mut small).err(),
            Some(Error::BufferSize)
        );
        let mut p = m.params();
        p.b1 = &p.b1[..10];
        let mut out = vec![0u8; F32_BLOB_MAX_LEN];
        assert_eq!(
            encode_f32(&p, &m.header, &mut out).err(),
            Some(Error::BufferSize)
        );
    });
}
