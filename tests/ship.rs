//! The shipped int8 blob is reproducible: deriving it again from the
//! shipped f32 blob, exactly as `models/ship.sh` does (`rlvo export --blob
//! models/agent_vo_f32.postcard --config models/agent_vo.toml
//! --quant int8`), gives the same bytes. Needs no data: the config's
//! synthetic training-range sequences calibrate int8.

use std::path::Path;

#[test]
fn reexport_int8_is_byte_identical() {
    let config = Path::new("models/agent_vo.toml");
    let out = Path::new(env!("CARGO_TARGET_TMPDIR")).join("reexport_int8.postcard");
    let report = host_train::rl::export::blob::export_int8_from_blob(
        Path::new("models/agent_vo_f32.postcard"),
        config,
        &out,
    )
    .unwrap();
    println!("{report}");
    let shipped = std::fs::read("models/agent_vo_int8.postcard").unwrap();
    let again = std::fs::read(&out).unwrap();
    assert!(
        again == shipped,
        "re-exported int8 blob differs from models/agent_vo_int8.postcard \
         ({} vs {} bytes): re-run `bash models/ship.sh --int8`",
        again.len(),
        shipped.len()
    );
    // and it is a valid int8 blob agent-core loads
    let mut q = Box::new(agent_core::ModelInt8::zeroed());
    agent_core::int8::decode_int8(&again, &mut q).unwrap();
}
