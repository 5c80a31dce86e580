//! Weight blobs: the byte format shared by the trainer (host) and the
//! device, loaded from a byte slice (e.g. flash) without allocation.
//!
//! Layout (all integers little endian):
//!
//! | bytes | content |
//! |---|---|
//! | 4 | [`MAGIC`] `b"RLVA"` |
//! | 2 | format version `u16` ([`FORMAT_VERSION`]) |
//! | 4 | payload length `n` (`u32`) |
//! | n | payload |
//! | 4 | CRC-32 (IEEE) of the payload (`u32`) |
//!
//! The payload is postcard: the [`Header`] (postcard-encoded struct), then
//! each tensor as a postcard sequence (varint element count, then the
//! elements: f32 as 4 little-endian bytes, i8 as one byte), in the order of
//! [`crate::model::F32_TENSORS`] for f32 blobs or
//! [`crate::int8::INT8_TENSORS`] for int8 blobs. So the payload equals
//! `postcard::to_slice(&(header, tensor_0, tensor_1, ...))` with each tensor
//! a `&[f32]` / `&[i8]`; nothing follows the last tensor.
//!
//! Decoding checks, in order: magic ([`Error::BadMagic`]), version
//! ([`Error::UnsupportedVersion`]), declared length vs slice
//! ([`Error::Truncated`]), CRC ([`Error::CrcMismatch`]), nothing after the
//! CRC ([`Error::TrailingBytes`]), header encoding
//! ([`Error::Malformed`]), dimensions ([`Error::DimensionMismatch`]),
//! quantisation kind ([`Error::WrongQuantisation`]), header values and the
//! grid table against `vo_core::GRID_CELL_SIZES`
//! ([`Error::NonFinite`] / [`Error::InvalidValue`]), tensor lengths and
//! trailing bytes ([`Error::Malformed`]), tensor values
//! ([`Error::NonFinite`] / [`Error::InvalidValue`]). On error the target
//! model is left partly written and must not be used.

use crate::crc32::crc32;
use crate::model::{ActorParamsF32, Header, ModelF32, Quantisation, F32_TENSORS};
use crate::Error;

/// First four bytes of every agent blob.
pub const MAGIC: [u8; 4] = *b"RLVA";
/// The blob format version this build reads and writes.
pub const FORMAT_VERSION: u16 = 1;
/// Bytes before the payload (magic, version, payload length).
pub const PREAMBLE_LEN: usize = 10;
/// Bytes after the payload (CRC-32).
pub const TRAILER_LEN: usize = 4;
/// Upper bound on the postcard size of a [`Header`].
pub const HEADER_MAX_LEN: usize = 320;

/// Bytes of a postcard varint holding `n`.
pub const fn varint_len(n: usize) -> usize {
    let mut len = 1;
    let mut v = n >> 7;
    while v != 0 {
        len += 1;
        v >>= 7;
    }
    len
}

/// Upper bound on the size of an f32 blob (exact size: [`encode_f32`]'s
/// return value). About 613 KiB for the reference dimensions.
pub const F32_BLOB_MAX_LEN: usize = {
    let mut n = PREAMBLE_LEN + HEADER_MAX_LEN + TRAILER_LEN;
    let mut i = 0;
    while i < F32_TENSORS.len() {
        n += varint_len(F32_TENSORS[i].1) + 4 * F32_TENSORS[i].1;
        i += 1;
    }
    n
};

/// Reads the blob's header without decoding tensors (checks preamble,
/// length, CRC and header encoding only).
pub fn read_header(bytes: &[u8]) -> Result<Header, Error> {
    let payload = payload(bytes)?;
    let (header, _) = postcard::take_from_bytes::<Header>(payload).map_err(|_| Error::Malformed)?;
    Ok(header)
}

/// Checks the preamble and CRC and returns the payload. Nothing may follow
/// the CRC ([`Error::TrailingBytes`]): a blob is one exact byte string, so
/// whatever is appended to it cannot ride along into an export.
pub(crate) fn payload(bytes: &[u8]) -> Result<&[u8], Error> {
    let magic_got = bytes.get(..MAGIC.len().min(bytes.len())).unwrap_or(&[]);
    if magic_got != &MAGIC[..magic_got.len()] {
        return Err(Error::BadMagic);
    }
    let pre = bytes.get(..PREAMBLE_LEN).ok_or(Error::Truncated)?;
    let version = u16::from_le_bytes([pre[4], pre[5]]);
    if version != FORMAT_VERSION {
        return Err(Error::UnsupportedVersion(version));
    }
    let len = u32::from_le_bytes([pre[6], pre[7], pre[8], pre[9]]) as usize;
    let end = PREAMBLE_LEN.checked_add(len).ok_or(Error::Truncated)?;
    let payload = bytes.get(PREAMBLE_LEN..end).ok_or(Error::Truncated)?;
    let crc = bytes
        .get(end..end.saturating_add(TRAILER_LEN))
        .ok_or(Error::Truncated)?;
    if u32::from_le_bytes([crc[0], crc[1], crc[2], crc[3]]) != crc32(payload) {
        return Err(Error::CrcMismatch);
    }
    if bytes.len() != end.saturating_add(TRAILER_LEN) {
        return Err(Error::TrailingBytes);
    }
    Ok(payload)
}

/// The grid head's cell sizes must be sizes the VO accepts
/// (`vo_core::GRID_CELL_SIZES`): a blob that passes its checks must not fail
/// later, mid-run, when its first grid decision reaches the VO.
fn check_grid_table(header: &Header) -> Result<(), Error> {
    if header
        .grid_cell_px
        .iter()
        .all(|g| vo_core::GRID_CELL_SIZES.contains(g))
    {
        Ok(())
    } else {
        Err(Error::InvalidValue)
    }
}

/// Sequential tensor reader over a payload.
pub(crate) struct Reader<'a> {
    rest: &'a [u8],
}

impl<'a> Reader<'a> {
    /// Decodes and validates the header; `rest` starts at the first tensor.
    pub(crate) fn open(payload: &'a [u8], kind: Quantisation) -> Result<(Header, Self), Error> {
        let (header, rest) =
            postcard::take_from_bytes::<Header>(payload).map_err(|_| Error::Malformed)?;
        if !header.dims.matches_compiled() {
            return Err(Error::DimensionMismatch);
        }
        if header.quantisation != kind {
            return Err(Error::WrongQuantisation);
        }
        header.validate()?;
        check_grid_table(&header)?;
        Ok((header, Reader { rest }))
    }

    fn len_prefix(&mut self, expected: usize) -> Result<(), Error> {
        let (n, rest) =
            postcard::take_from_bytes::<u32>(self.rest).map_err(|_| Error::Malformed)?;
        if n as usize != expected {
            return Err(Error::Malformed);
        }
        self.rest = rest;
        Ok(())
    }

    /// Reads one f32 tensor of exactly `dst.len()` elements; rejects
    /// non-finite values.
    pub(crate) fn f32s(&mut self, dst: &mut [f32]) -> Result<(), Error> {
        self.len_prefix(dst.len())?;
        let n = dst.len().checked_mul(4).ok_or(Error::Malformed)?;
        let (data, rest) = self.rest.split_at_checked(n).ok_or(Error::Malformed)?;
        for (d, c) in dst.iter_mut().zip(data.chunks_exact(4)) {
            let v = f32::from_le_bytes([c[0], c[1], c[2], c[3]]);
            if !v.is_finite() {
                return Err(Error::NonFinite);
            }
            *d = v;
        }
        self.rest = rest;
        Ok(())
    }

    /// Borrows one i8 tensor of exactly `n` elements as its bytes (read in
    /// place, no copy).
    pub(crate) fn bytes(&mut self, n: usize) -> Result<&'a [u8], Error> {
        self.len_prefix(n)?;
        let (data, rest) = self.rest.split_at_checked(n).ok_or(Error::Malformed)?;
        self.rest = rest;
        Ok(data)
    }

    /// Fails unless every byte was consumed.
    pub(crate) fn finish(self) -> Result<(), Error> {
        if self.rest.is_empty() {
            Ok(())
        } else {
            Err(Error::Malformed)
        }
    }
}

/// Sequential blob writer into a caller buffer.
pub(crate) struct Writer<'a> {
    out: &'a mut [u8],
    pos: usize,
}

impl<'a> Writer<'a> {
    /// Starts a blob: reserves the preamble and writes the header.
    pub(crate) fn start(out: &'a mut [u8], header: &Header) -> Result<Self, Error> {
        check_grid_table(header)?;
        let mut w = Writer {
            out,
            pos: PREAMBLE_LEN,
        };
        if w.out.len() < PREAMBLE_LEN {
            return Err(Error::BufferSize);
        }
        let rest = w.out.get_mut(w.pos..).ok_or(Error::BufferSize)?;
        let used = postcard::to_slice(header, rest)
            .map_err(|_| Error::BufferSize)?
            .len();
        w.pos += used;
        Ok(w)
    }

    fn bytes(&mut self, b: &[u8]) -> Result<(), Error> {
        let end = self.pos.checked_add(b.len()).ok_or(Error::BufferSize)?;
        let dst = self.out.get_mut(self.pos..end).ok_or(Error::BufferSize)?;
        dst.copy_from_slice(b);
        self.pos = end;
        Ok(())
    }

    fn len_prefix(&mut self, n: usize) -> Result<(), Error> {
        let n = u32::try_from(n).map_err(|_| Error::BufferSize)?;
        let rest = self.out.get_mut(self.pos..).ok_or(Error::BufferSize)?;
        let used = postcard::to_slice(&n, rest)
            .map_err(|_| Error::BufferSize)?
            .len();
        self.pos += used;
        Ok(())
    }

    /// Writes one f32 tensor.
    pub(crate) fn f32s(&mut self, t: &[f32]) -> Result<(), Error> {
        self.len_prefix(t.len())?;
        for v in t {
            self.bytes(&v.to_le_bytes())?;
        }
        Ok(())
    }

    /// Writes one i8 tensor.
    pub(crate) fn i8s(&mut self, t: &[i8]) -> Result<(), Error> {
        self.len_prefix(t.len())?;
        for v in t {
            self.bytes(&v.to_le_bytes())?;
        }
        Ok(())
    }

    /// Fills in the preamble, appends the CRC; returns the blob length.
    pub(crate) fn finish(mut self) -> Result<usize, Error> {
        let payload_len = self.pos - PREAMBLE_LEN;
        let crc = crc32(
            self.out
                .get(PREAMBLE_LEN..self.pos)
                .ok_or(Error::BufferSize)?,
        );
        self.bytes(&crc.to_le_bytes())?;
        let len = u32::try_from(payload_len).map_err(|_| Error::BufferSize)?;
        let pre = self.out.get_mut(..PREAMBLE_LEN).ok_or(Error::BufferSize)?;
        pre[..4].copy_from_slice(&MAGIC);
        pre[4..6].copy_from_slice(&FORMAT_VERSION.to_le_bytes());
        pre[6..10].copy_from_slice(&len.to_le_bytes());
        Ok(self.pos)
    }
}

/// Writes an f32 blob of `params` into `out`; returns the bytes written.
/// The header's quantisation is forced to [`Quantisation::F32`]. Errors:
/// [`Error::BufferSize`] (a tensor of the wrong length, or `out` shorter
/// than the blob; [`F32_BLOB_MAX_LEN`] always suffices), and the header and
/// value errors of [`Header::validate`] / [`ActorParamsF32::validate`].
pub fn encode_f32(
    params: &ActorParamsF32<'_>,
    header: &Header,
    out: &mut [u8],
) -> Result<usize, Error> {
    params.validate()?;
    header.validate()?;
    let mut h = *header;
    h.quantisation = Quantisation::F32;
    let mut w = Writer::start(out, &h)?;
    for t in params.tensors() {
        w.f32s(t)?;
    }
    w.finish()
}

/// Decodes an f32 blob into `model` (no allocation: the tensors are copied
/// into the model's fixed arrays). Error order: see the module docs.
pub fn decode_f32(bytes: &[u8], model: &mut ModelF32) -> Result<(), Error> {
    let payload = payload(bytes)?;
    let (header, mut r) = Reader::open(payload, Quantisation::F32)?;
    for t in model.tensors_mut() {
        r.f32s(t)?;
    }
    r.finish()?;
    model.header = header;
    Ok(())
}
