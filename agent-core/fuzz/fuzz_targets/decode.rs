//! Fuzz target of the blob decoders. The first input byte picks the mode:
//! even: the bytes are a blob as is (exercises magic, version, length and
//! CRC checks); odd: the rest is wrapped in a valid preamble and CRC, so
//! the fuzzer reaches the postcard header and tensor decoding. Any decoded
//! model is run once on a fixed observation (must not panic).
#![no_main]

use std::sync::Mutex;

use agent_core::blob::{FORMAT_VERSION, MAGIC};
use agent_core::observation::Observation;
use agent_core::{crc32, decode_f32, decode_int8, forward_f32_logits, ModelF32, ModelInt8, Scratch};
use libfuzzer_sys::fuzz_target;

struct State {
    f32: Box<ModelF32>,
    int8: Box<ModelInt8>,
    scratch: Box<Scratch<180>>,
}

static STATE: Mutex<Option<State>> = Mutex::new(None);

fuzz_target!(|data: &[u8]| {
    let Some((&mode, rest)) = data.split_first() else {
        return;
    };
    let blob: Vec<u8> = if mode % 2 == 0 {
        rest.to_vec()
    } else {
        let mut b = MAGIC.to_vec();
        b.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
        b.extend_from_slice(&(rest.len() as u32).to_le_bytes());
        b.extend_from_slice(rest);
        b.extend_from_slice(&crc32(rest).to_le_bytes());
        b
    };
    let mut guard = STATE.lock().unwrap();
    let st = guard.get_or_insert_with(|| State {
        f32: Box::new(ModelF32::zeroed()),
        int8: Box::new(ModelInt8::zeroed()),
        scratch: Box::new(Scratch::new()),
    });
    let mut obs: Observation = Observation::new([0.5; 24]);
    for i in 0..20 {
        obs.push(0.1 * i as f32, 0.05 * i as f32, 0.5);
    }
    if decode_f32(&blob, &mut st.f32).is_ok() {
        let _ = forward_f32_logits(&st.f32, &obs);
    }
    if decode_int8(&blob, &mut st.int8).is_ok() {
        let _ = st.int8.logits(&obs, &mut st.scratch);
    }
});
