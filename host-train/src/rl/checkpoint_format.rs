//! The framing of a training checkpoint file (`rl::export::checkpoint`
//! holds what is inside): a signature, a version, the body's length and a
//! CRC-32 of the body, so a damaged, truncated or extended file is refused
//! before its body is decoded. Built without the training stack, so the
//! checks are tested in every build.
//!
//! ```text
//! file := MAGIC "RLVOCKPT" | version u32 LE (2) | body length u64 LE | body (postcard) | CRC-32(body) u32 LE
//! ```
//!
//! Version 1 files (no length, no CRC; written before checksums) are
//! refused with an error naming the file and the fix: their weights cannot
//! be verified, and a flipped bit would train on or ship silently.

use std::path::Path;

use crate::error::{Error, Result};

/// File signature.
pub const MAGIC: &[u8; 8] = b"RLVOCKPT";
/// Format version (bump on incompatible changes).
pub const VERSION: u32 = 2;
/// The version without length and checksum: refused, unverifiable.
pub const VERSION_UNCHECKED: u32 = 1;

/// `body` framed: signature, version, length, body, CRC-32 of the body.
pub fn frame(body: &[u8]) -> Vec<u8> {
    let mut bytes = Vec::with_capacity(body.len() + 24);
    bytes.extend_from_slice(MAGIC);
    bytes.extend_from_slice(&VERSION.to_le_bytes());
    bytes.extend_from_slice(&(body.len() as u64).to_le_bytes());
    bytes.extend_from_slice(body);
    bytes.extend_from_slice(&agent_core::crc32(body).to_le_bytes());
    bytes
}

/// The body of the framed file `bytes` (read from `path`), its signature,
/// version, length and CRC verified; every error is an
/// [`Error::Checkpoint`] naming `path`.
pub fn body<'a>(bytes: &'a [u8], path: &Path) -> Result<&'a [u8]> {
    let bad = |msg: String| Error::Checkpoint {
        path: path.to_path_buf(),
        msg,
    };
    if bytes.len() < 12 || &bytes[..8] != MAGIC {
        return Err(bad("not an rlvo checkpoint (bad signature)".into()));
    }
    let version = u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]);
    let body = match version {
        VERSION => {
            let len = bytes
                .get(12..20)
                .and_then(|b| b.try_into().ok())
                .map(u64::from_le_bytes)
                .ok_or_else(|| bad("truncated header".into()))?;
            let end = usize::try_from(len)
                .ok()
                .and_then(|n| n.checked_add(20))
                .filter(|&end| end.checked_add(4) == Some(bytes.len()))
                .ok_or_else(|| {
                    bad(format!(
                        "length {len} does not match the file ({} bytes): truncated or \
                             extended",
                        bytes.len()
                    ))
                })?;
            let body = &bytes[20..end];
            let stored =
                u32::from_le_bytes([bytes[end], bytes[end + 1], bytes[end + 2], bytes[end + 3]]);
            if agent_core::crc32(body) != stored {
                return Err(bad(
                    "checksum mismatch: the file is damaged (restore it or train again)".into(),
                ));
            }
            body
        }
        VERSION_UNCHECKED => {
            return Err(bad(format!(
                "format version {VERSION_UNCHECKED} (written before checkpoints carried a \
                     checksum): its weights cannot be verified, so it is not loaded; train \
                     again (`rlvo train --config CONFIG --overwrite`) to write a version \
                     {VERSION} checkpoint"
            )))
        }
        _ => return Err(bad(format!("format version {version}, expected {VERSION}"))),
    };
    Ok(body)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn path() -> &'static Path {
        Path::new("runs/x/checkpoint.postcard")
    }

    fn msg(bytes: &[u8]) -> String {
        let e = body(bytes, path()).unwrap_err();
        assert!(matches!(e, Error::Checkpoint { .. }), "{e:?}");
        let m = e.to_string();
        assert!(
            m.starts_with("runs/x/checkpoint.postcard: invalid checkpoint: "),
            "{m}"
        );
        m
    }

    #[test]
    fn framed_body_reads_back_and_damage_is_refused() {
        let framed = frame(b"weights and optimizer");
        assert_eq!(body(&framed, path()).unwrap(), b"weights and optimizer");
        let mut flipped = framed.clone();
        flipped[25] ^= 0x04;
        assert!(msg(&flipped).contains("checksum mismatch"));
        assert!(msg(&framed[..framed.len() - 1]).contains("does not match the file"));
        let mut extended = framed.clone();
        extended.push(0);
        assert!(msg(&extended).contains("does not match the file"));
        assert!(msg(b"RLVOCKP").contains("bad signature"));
        let mut v3 = framed.clone();
        v3[8] = 3;
        assert!(msg(&v3).contains("format version 3, expected 2"));
    }

    #[test]
    fn version_1_checkpoint_without_checksum_is_refused_naming_the_file_and_the_fix() {
        // version 1 files used to load unverified
        let mut bytes = MAGIC.to_vec();
        bytes.extend_from_slice(&VERSION_UNCHECKED.to_le_bytes());
        bytes.extend_from_slice(&[0u8; 64]);
        let m = msg(&bytes);
        assert!(
            m.contains("format version 1") && m.contains("cannot be verified"),
            "{m}"
        );
        assert!(m.contains("rlvo train --config CONFIG --overwrite"), "{m}");
    }
}
