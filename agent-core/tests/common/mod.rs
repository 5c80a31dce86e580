//! Shared helpers of the agent-core integration tests.
#![allow(dead_code)]

pub mod room;

use agent_core::blob::{PREAMBLE_LEN, TRAILER_LEN};
use agent_core::{crc32, Header, ModelF32};

/// Runs `f` on a thread with a 256 MiB stack: the fixed-size models are
/// hundreds of KiB and tests hold several.
pub fn big_stack<T: Send + 'static>(f: impl FnOnce() -> T + Send + 'static) -> T {
    std::thread::Builder::new()
        .stack_size(256 << 20)
        .spawn(f)
        .expect("spawn test thread")
        .join()
        .expect("test thread panicked")
}

/// A boxed, randomly initialised f32 model.
pub fn model(seed: u64) -> Box<ModelF32> {
    let mut m = Box::new(ModelF32::zeroed());
    agent_core::synthetic::random_model(seed, &mut m);
    m
}

/// Splits a blob into (header bytes length, payload) for surgery.
pub fn payload(blob: &[u8]) -> Vec<u8> {
    blob[PREAMBLE_LEN..blob.len() - TRAILER_LEN].to_vec()
}

/// A blob around `payload` with a correct preamble and CRC.
pub fn wrap(payload: &[u8]) -> Vec<u8> {
    let mut b = Vec::new();
    b.extend_from_slice(&agent_core::blob::MAGIC);
    b.extend_from_slice(&agent_core::blob::FORMAT_VERSION.to_le_bytes());
    b.extend_from_slice(&(payload.len() as u32).to_le_bytes());
    b.extend_from_slice(payload);
    b.extend_from_slice(&crc32(payload).to_le_bytes());
    b
}

/// Replaces the header of a valid blob, keeping its tensors.
pub fn with_header(blob: &[u8], header: &Header) -> Vec<u8> {
    let p = payload(blob);
    let (_, rest) = postcard::take_from_bytes::<Header>(&p).expect("valid header");
    let mut buf = [0u8; 512];
    let h = postcard::to_slice(header, &mut buf).expect("header fits");
    let mut np = h.to_vec();
    np.extend_from_slice(rest);
    wrap(&np)
}

/// Header length in bytes of a valid blob's payload.
pub fn header_len(blob: &[u8]) -> usize {
    let p = payload(blob);
    let (_, rest) = postcard::take_from_bytes::<Header>(&p).expect("valid header");
    p.len() - rest.len()
}
