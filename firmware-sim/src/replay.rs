//! The compact replay format: a recorded camera sequence the firmware can
//! parse without an allocator.
//!
//! ```text
//! file    := MAGIC "RLVOREPL" (8 bytes) | version u16 LE | record(header) | record(frame) * frame_count
//! record  := len u32 LE | payload [len bytes, postcard] | crc32(payload) u32 LE
//! header  := ReplayHeader  (calibration with the frame size, frame count)
//! frame   := index u32, timestamp f64, optional GT pose [tx ty tz qx qy qz qw], pixels (u8, row-major)
//! ```
//!
//! Every record carries its own CRC-32, so a corrupted frame is detected
//! where it is, and each record is length-prefixed, so a reader streaming
//! from a camera driver or a semihosting file needs only one frame buffer.
//! Frame pixels deserialise as a borrowed slice of that buffer (zero copy).

use serde::{Deserialize, Serialize};
use vo_core::{Camera, Distortion, Se3, So3, Vec3};

use crate::error::Error;
use agent_core::{crc32, Crc32};

/// First bytes of every replay file.
pub const MAGIC: [u8; 8] = *b"RLVOREPL";
/// Format version this build reads and writes.
pub const VERSION: u16 = 1;
/// Bytes of a record besides its payload (length prefix + CRC).
pub const RECORD_OVERHEAD: usize = 8;
/// Upper bound on the postcard bytes of a frame payload besides its pixels
/// (index, timestamp, pose option, slice length varint).
pub const FRAME_PAYLOAD_OVERHEAD: usize = 5 + 8 + 1 + 7 * 8 + 5;
/// Upper bound on the header payload.
pub const HEADER_PAYLOAD_MAX: usize = 128;
/// Lower bound on the postcard bytes of a frame payload besides its pixels
/// (index varint, timestamp, pose tag, slice length varint): with the frame
/// size it bounds how many frames a file of a given length can hold.
pub const FRAME_PAYLOAD_MIN_OVERHEAD: usize = 1 + 8 + 1 + 1;
/// Largest frame side a replay may declare (pixels).
pub const MAX_SIDE: u32 = 8192;
/// Largest focal length a replay may declare (pixels): beyond it the camera
/// sees a field of view under a hundredth of a degree, a corrupt value.
pub const MAX_FOCAL_PX: f64 = 1e5;
/// Largest magnitude of a distortion coefficient: real lenses are within
/// about 2 (fisheye and the TUM k3 = 1.16 included); 1e10 is corruption.
pub const MAX_DISTORTION_COEFF: f64 = 10.0;
/// Ground-truth quaternions must have `|norm - 1|` at most this (the writer
/// stores unit quaternions to about 1e-16).
pub const GT_QUATERNION_TOLERANCE: f64 = 1e-6;

/// Why `camera` is unusable as a replay's calibration, or `None`: zero or
/// over-large size ([`MAX_SIDE`]), a non-finite value, a focal length
/// outside `(0, MAX_FOCAL_PX]`, a principal point more than one image size
/// outside the image, a distortion coefficient beyond
/// [`MAX_DISTORTION_COEFF`]. Used by the reader, the writer and the host's
/// dataset readers, so every tool agrees on what a sane camera is.
pub fn camera_fault(c: &Camera) -> Option<&'static str> {
    let coeffs: &[f64] = match &c.distortion {
        Distortion::None => &[],
        Distortion::RadTan { k1, k2, p1, p2, k3 } => &[*k1, *k2, *p1, *p2, *k3],
        Distortion::Equidistant { k1, k2, k3, k4 } => &[*k1, *k2, *k3, *k4],
    };
    let (w, h) = (f64::from(c.width), f64::from(c.height));
    if c.width == 0 || c.height == 0 {
        Some("zero frame size")
    } else if c.width > MAX_SIDE || c.height > MAX_SIDE {
        Some("frame side above 8192 pixels")
    } else if ![c.fx, c.fy, c.cx, c.cy].iter().all(|v| v.is_finite())
        || !coeffs.iter().all(|v| v.is_finite())
    {
        Some("non-finite value")
    } else if !(c.fx > 0.0 && c.fy > 0.0 && c.fx <= MAX_FOCAL_PX && c.fy <= MAX_FOCAL_PX) {
        Some("focal length not in (0, 1e5] pixels")
    } else if !(c.cx >= -w && c.cx <= 2.0 * w && c.cy >= -h && c.cy <= 2.0 * h) {
        Some("principal point more than one image size outside the image")
    } else if coeffs.iter().any(|k| k.abs() > MAX_DISTORTION_COEFF) {
        Some("distortion coefficient beyond +-10")
    } else {
        None
    }
}

/// Lens distortion as stored in a replay (mirrors [`vo_core::Distortion`]).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum DistortionRecord {
    /// No distortion.
    None,
    /// Radial-tangential `k1 k2 p1 p2` (k3 = 0, the EuRoC model).
    RadTan([f64; 4]),
    /// Equidistant `k1 k2 k3 k4`.
    Equidistant([f64; 4]),
    /// Radial-tangential with a sixth-order term, `k1 k2 p1 p2 k3` (OpenCV
    /// order, TUM RGB-D freiburg1/2). Appended, so replays without k3 keep
    /// their bytes.
    RadTan5([f64; 5]),
}

/// The calibration as stored in a replay (mirrors [`vo_core::Camera`]).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CameraRecord {
    /// Frame width in pixels.
    pub width: u32,
    /// Frame height in pixels.
    pub height: u32,
    /// Intrinsics `fx fy cx cy`.
    pub intrinsics: [f64; 4],
    /// Lens distortion.
    pub distortion: DistortionRecord,
}

impl From<&Camera> for CameraRecord {
    fn from(c: &Camera) -> Self {
        let distortion = match c.distortion {
            Distortion::None => DistortionRecord::None,
            Distortion::RadTan {
                k1,
                k2,
                p1,
                p2,
                k3: 0.0,
            } => DistortionRecord::RadTan([k1, k2, p1, p2]),
            Distortion::RadTan { k1, k2, p1, p2, k3 } => {
                DistortionRecord::RadTan5([k1, k2, p1, p2, k3])
            }
            Distortion::Equidistant { k1, k2, k3, k4 } => {
                DistortionRecord::Equidistant([k1, k2, k3, k4])
            }
        };
        Self {
            width: c.width,
            height: c.height,
            intrinsics: [c.fx, c.fy, c.cx, c.cy],
            distortion,
        }
    }
}

impl CameraRecord {
    /// The `vo_core` camera; [`Error::InvalidCamera`] when
    /// [`camera_fault`] finds it unusable.
    pub fn camera(&self) -> Result<Camera, Error> {
        let [fx, fy, cx, cy] = self.intrinsics;
        let distortion = match self.distortion {
            DistortionRecord::None => Distortion::None,
            DistortionRecord::RadTan([k1, k2, p1, p2]) => Distortion::RadTan {
                k1,
                k2,
                p1,
                p2,
                k3: 0.0,
            },
            DistortionRecord::RadTan5([k1, k2, p1, p2, k3]) => {
                Distortion::RadTan { k1, k2, p1, p2, k3 }
            }
            DistortionRecord::Equidistant([k1, k2, k3, k4]) => {
                Distortion::Equidistant { k1, k2, k3, k4 }
            }
        };
        let camera = Camera {
            width: self.width,
            height: self.height,
            fx,
            fy,
            cx,
            cy,
            distortion,
        };
        match camera_fault(&camera) {
            Some(reason) => Err(Error::InvalidCamera { reason }),
            None => Ok(camera),
        }
    }
}

/// The replay header record.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ReplayHeader {
    /// Calibration; its `width x height` is the frame size.
    pub camera: CameraRecord,
    /// Number of frame records that follow.
    pub frame_count: u32,
}

impl ReplayHeader {
    /// Pixels per frame (`width * height`), saturating.
    pub fn frame_pixels(&self) -> u32 {
        self.camera.width.saturating_mul(self.camera.height)
    }

    /// Buffer bytes a reader needs for one frame record.
    pub fn frame_record_capacity(&self) -> usize {
        (self.frame_pixels() as usize)
            .saturating_add(FRAME_PAYLOAD_OVERHEAD)
            .saturating_add(RECORD_OVERHEAD)
    }

    /// Most frames of this size that `bytes` bytes of frame records can
    /// hold: what a reader holding the whole file checks the header's frame
    /// count against before sizing anything from it.
    pub fn max_frames_in(&self, bytes: usize) -> u32 {
        let per_frame = (self.frame_pixels() as usize)
            .saturating_add(FRAME_PAYLOAD_MIN_OVERHEAD)
            .saturating_add(RECORD_OVERHEAD);
        u32::try_from(bytes / per_frame).unwrap_or(u32::MAX)
    }
}

/// One frame record; `pixels` borrows the reader's buffer.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Frame<'a> {
    /// Frame index, 0-based and consecutive.
    pub index: u32,
    /// Timestamp in seconds.
    pub timestamp: f64,
    /// Ground-truth `T_world_cam` as `[tx ty tz qx qy qz qw]`, when recorded.
    pub gt_pose: Option<[f64; 7]>,
    /// Greyscale pixels, row-major, `width * height` bytes.
    #[serde(borrow)]
    pub pixels: &'a [u8],
}

/// A frame record without its pixels: what
/// [`ReplayReader::next_frame_in_place`] returns (the pixels went to the
/// caller's buffer). Its postcard encoding is the start of a [`Frame`]'s.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct FrameHead {
    /// Frame index, 0-based and consecutive.
    pub index: u32,
    /// Timestamp in seconds.
    pub timestamp: f64,
    /// Ground-truth `T_world_cam` as `[tx ty tz qx qy qz qw]`, when recorded.
    pub gt_pose: Option<[f64; 7]>,
}

/// Most bytes of a frame payload before its first pixel: the head (index
/// varint, timestamp, ground-truth option) and the pixel count (a varint of
/// the pointer width, at most 10 bytes).
pub const FRAME_HEAD_MAX: usize = 5 + 8 + 1 + 7 * 8 + 10;

impl Frame<'_> {
    /// The record without its pixels.
    pub fn head(&self) -> FrameHead {
        FrameHead {
            index: self.index,
            timestamp: self.timestamp,
            gt_pose: self.gt_pose,
        }
    }

    /// [`FrameHead::check`].
    pub fn check(&self, previous: Option<f64>) -> Result<(), Error> {
        self.head().check(previous)
    }

    /// [`FrameHead::gt_se3`].
    pub fn gt_se3(&self) -> Option<Se3> {
        self.head().gt_se3()
    }
}

impl FrameHead {
    /// Check the values a CRC cannot vouch for: a finite timestamp greater
    /// than `previous` (the last frame's, if any), and a ground-truth pose
    /// of finite values with a unit quaternion
    /// ([`GT_QUATERNION_TOLERANCE`]).
    pub fn check(&self, previous: Option<f64>) -> Result<(), Error> {
        let t = self.timestamp;
        // both finite here (a previous frame passed this check): `<=` is exact
        if !t.is_finite() || previous.is_some_and(|p| t <= p) {
            return Err(Error::Timestamp { frame: self.index });
        }
        if let Some(p) = &self.gt_pose {
            let norm2 = p[3] * p[3] + p[4] * p[4] + p[5] * p[5] + p[6] * p[6];
            // |n - 1| <= tol  <=>  |n^2 - 1| <= ~2 tol (for small tol)
            let unit = (norm2 - 1.0).abs() <= 2.0 * GT_QUATERNION_TOLERANCE;
            if !(p.iter().all(|v| v.is_finite()) && unit) {
                return Err(Error::GroundTruth { frame: self.index });
            }
        }
        Ok(())
    }

    /// The ground-truth pose, if recorded and a valid rotation.
    pub fn gt_se3(&self) -> Option<Se3> {
        let p = self.gt_pose?;
        let r = So3::from_quaternion_xyzw(p[3], p[4], p[5], p[6])?;
        Some(Se3::new(r, Vec3::new(p[0], p[1], p[2])))
    }
}

/// Where a reader gets its bytes: a slice in flash/RAM, a file, a driver.
pub trait ByteSource {
    /// Fill `buf` completely; `Ok(false)` if the source ended first (what
    /// was read is then unspecified), `Err` on a device error.
    fn read_exact(&mut self, buf: &mut [u8]) -> Result<bool, Error>;

    /// True when the source has no bytes left (consumes one byte when it
    /// has: only called once the reader expects the end).
    fn at_end(&mut self) -> Result<bool, Error> {
        let mut probe = [0u8; 1];
        Ok(!self.read_exact(&mut probe)?)
    }
}

/// A [`ByteSource`] over a byte slice (a replay in memory or flash).
#[derive(Clone, Debug)]
pub struct SliceSource<'a> {
    data: &'a [u8],
}

impl<'a> SliceSource<'a> {
    /// Read from `data`.
    pub fn new(data: &'a [u8]) -> Self {
        Self { data }
    }
}

impl ByteSource for SliceSource<'_> {
    fn read_exact(&mut self, buf: &mut [u8]) -> Result<bool, Error> {
        match (self.data.get(..buf.len()), self.data.get(buf.len()..)) {
            (Some(head), Some(rest)) => {
                buf.copy_from_slice(head);
                self.data = rest;
                Ok(true)
            }
            _ => {
                self.data = &[];
                Ok(false)
            }
        }
    }

    fn at_end(&mut self) -> Result<bool, Error> {
        Ok(self.data.is_empty())
    }
}

/// Decode a whole record payload: postcard for `T` with no byte left over
/// (a payload longer than its value is malformed, not padding).
fn decode_exact<'b, T: Deserialize<'b>>(payload: &'b [u8], record: u32) -> Result<T, Error> {
    match postcard::take_from_bytes::<T>(payload) {
        Ok((value, [])) => Ok(value),
        _ => Err(Error::Malformed { record }),
    }
}

/// Read one record into `buf`; returns the payload length. The payload is
/// `buf[..len]`, checked against its CRC.
fn read_record<S: ByteSource>(src: &mut S, buf: &mut [u8], record: u32) -> Result<usize, Error> {
    let mut word = [0u8; 4];
    if !src.read_exact(&mut word)? {
        return Err(Error::Truncated { record });
    }
    let len = u32::from_le_bytes(word);
    let capacity = u32::try_from(buf.len()).unwrap_or(u32::MAX);
    let Some(payload) = buf.get_mut(..len as usize) else {
        return Err(Error::FrameTooLarge {
            record,
            needed: len,
            capacity,
        });
    };
    if !src.read_exact(payload)? || !src.read_exact(&mut word)? {
        return Err(Error::Truncated { record });
    }
    if crc32(payload) != u32::from_le_bytes(word) {
        return Err(Error::Checksum { record });
    }
    Ok(len as usize)
}

/// Streams a replay one frame at a time through a caller-owned buffer.
#[derive(Debug)]
pub struct ReplayReader<S> {
    src: S,
    header: ReplayHeader,
    next: u32,
    /// Timestamp of the last frame read (they must increase).
    last_timestamp: Option<f64>,
    /// Set once the reader has failed or checked the end of the data.
    done: bool,
}

impl<S: ByteSource> ReplayReader<S> {
    /// Read and check the magic, version and header.
    pub fn open(mut src: S) -> Result<Self, Error> {
        let mut magic = [0u8; 10];
        if !src.read_exact(&mut magic)? {
            return Err(Error::Truncated { record: 0 });
        }
        if magic[..8] != MAGIC {
            return Err(Error::BadMagic);
        }
        let version = u16::from_le_bytes([magic[8], magic[9]]);
        if version != VERSION {
            return Err(Error::UnsupportedVersion { found: version });
        }
        let mut buf = [0u8; HEADER_PAYLOAD_MAX];
        let len = read_record(&mut src, &mut buf, 0)?;
        let payload = buf.get(..len).ok_or(Error::Malformed { record: 0 })?;
        let header: ReplayHeader = decode_exact(payload, 0)?;
        header.camera.camera()?;
        Ok(Self {
            src,
            header,
            next: 0,
            last_timestamp: None,
            done: false,
        })
    }

    /// The header.
    pub fn header(&self) -> &ReplayHeader {
        &self.header
    }

    /// The calibration (checked in [`open`](Self::open)).
    pub fn camera(&self) -> Result<Camera, Error> {
        self.header.camera.camera()
    }

    /// Where the next record starts: `(frame index, record number, pixels
    /// expected)`, or `None` once the header's frame count is read (then,
    /// once, data after the last frame is an [`Error::TrailingBytes`]).
    fn next_record(&mut self) -> Result<Option<(u32, u32, u32)>, Error> {
        if self.done {
            return Ok(None);
        }
        if self.next >= self.header.frame_count {
            self.done = true;
            if !self.src.at_end()? {
                return Err(Error::TrailingBytes {
                    record: self.header.frame_count.saturating_add(1),
                });
            }
            return Ok(None);
        }
        let index = self.next;
        Ok(Some((
            index,
            index.saturating_add(1),
            self.header.frame_pixels(),
        )))
    }

    /// The next frame, decoded into `buf` (at least
    /// [`ReplayHeader::frame_record_capacity`] bytes for any frame to fit);
    /// `Ok(None)` after the header's frame count, once: data after the last
    /// frame is an [`Error::TrailingBytes`] then. Each frame is checked with
    /// [`Frame::check`].
    pub fn next_frame<'b>(&mut self, buf: &'b mut [u8]) -> Result<Option<Frame<'b>>, Error> {
        let Some((index, record, expected)) = self.next_record()? else {
            return Ok(None);
        };
        // any failure leaves the stream mid-record: poison the reader so it
        // stops for good instead of misparsing what follows
        self.done = true;
        let len = read_record(&mut self.src, buf, record)?;
        let payload = buf.get(..len).ok_or(Error::Malformed { record })?;
        let frame: Frame<'b> = decode_exact(payload, record)?;
        if frame.index != index {
            return Err(Error::FrameOrder {
                expected: index,
                found: frame.index,
            });
        }
        if frame.pixels.len() != expected as usize {
            return Err(Error::FrameSize {
                frame: index,
                expected,
                found: u32::try_from(frame.pixels.len()).unwrap_or(u32::MAX),
            });
        }
        frame.check(self.last_timestamp)?;
        self.last_timestamp = Some(frame.timestamp);
        self.next = index + 1;
        self.done = false;
        Ok(Some(frame))
    }

    /// [`next_frame`](Self::next_frame) without a frame buffer: the pixels
    /// are read straight into `pixels` (exactly
    /// [`ReplayHeader::frame_pixels`] bytes, e.g. the VO's
    /// `Vo::next_frame_mut`), the rest of the record through
    /// [`FRAME_HEAD_MAX`] bytes of stack. A record longer than `capacity`
    /// is [`Error::FrameTooLarge`]. Every input gives what `next_frame`
    /// with a `capacity`-byte buffer gives: the same frames, the same
    /// errors in the same order (the CRC is checked before any field is
    /// trusted). After an error `pixels` holds whatever was read.
    pub fn next_frame_in_place(
        &mut self,
        pixels: &mut [u8],
        capacity: usize,
    ) -> Result<Option<FrameHead>, Error> {
        let Some((index, record, expected)) = self.next_record()? else {
            return Ok(None);
        };
        if pixels.len() != expected as usize {
            return Err(Error::FrameSize {
                frame: index,
                expected,
                found: u32::try_from(pixels.len()).unwrap_or(u32::MAX),
            });
        }
        // as in `next_frame`: a failure poisons the reader
        self.done = true;
        let mut word = [0u8; 4];
        if !self.src.read_exact(&mut word)? {
            return Err(Error::Truncated { record });
        }
        let len = u32::from_le_bytes(word);
        if len as usize > capacity {
            return Err(Error::FrameTooLarge {
                record,
                needed: len,
                capacity: u32::try_from(capacity).unwrap_or(u32::MAX),
            });
        }
        let len = len as usize;
        let mut head_buf = [0u8; FRAME_HEAD_MAX];
        let first = head_buf
            .get_mut(..len.min(FRAME_HEAD_MAX))
            .ok_or(Error::Malformed { record })?;
        if !self.src.read_exact(first)? {
            return Err(Error::Truncated { record });
        }
        let mut crc = Crc32::new().update(first);
        let parsed = parse_head(first);
        match parsed {
            // a record of exactly one frame of this size: pixels in place
            Some((_, used, n)) if n == pixels.len() && used.checked_add(n) == Some(len) => {
                let (have, rest) = pixels.split_at_mut(first.len() - used);
                have.copy_from_slice(first.get(used..).ok_or(Error::Malformed { record })?);
                if !self.src.read_exact(rest)? {
                    return Err(Error::Truncated { record });
                }
                crc = crc.update(rest);
            }
            // anything else is an error once the CRC is checked: only the
            // CRC of the rest is needed
            _ => {
                let mut left = len - first.len();
                let mut chunk = [0u8; 64];
                while left > 0 {
                    let part = chunk.get_mut(..left.min(64)).ok_or(Error::Io)?;
                    if !self.src.read_exact(part)? {
                        return Err(Error::Truncated { record });
                    }
                    crc = crc.update(part);
                    left -= part.len();
                }
            }
        }
        if !self.src.read_exact(&mut word)? {
            return Err(Error::Truncated { record });
        }
        if crc.finish() != u32::from_le_bytes(word) {
            return Err(Error::Checksum { record });
        }
        let Some((head, _, n)) = parsed.filter(|&(_, used, n)| used.checked_add(n) == Some(len))
        else {
            return Err(Error::Malformed { record });
        };
        if head.index != index {
            return Err(Error::FrameOrder {
                expected: index,
                found: head.index,
            });
        }
        if n != expected as usize {
            return Err(Error::FrameSize {
                frame: index,
                expected,
                found: u32::try_from(n).unwrap_or(u32::MAX),
            });
        }
        head.check(self.last_timestamp)?;
        self.last_timestamp = Some(head.timestamp);
        self.next = index + 1;
        self.done = false;
        Ok(Some(head))
    }
}

/// The head of a frame payload and its pixel count, parsed as postcard
/// parses a [`Frame`] (the count as a slice length: a varint of the pointer
/// width); also the bytes they take. `None` where that parse fails.
fn parse_head(bytes: &[u8]) -> Option<(FrameHead, usize, usize)> {
    let (head, rest) = postcard::take_from_bytes::<FrameHead>(bytes).ok()?;
    #[cfg(target_pointer_width = "64")]
    let (n, rest) = postcard::take_from_bytes::<u64>(rest).ok()?;
    #[cfg(not(target_pointer_width = "64"))]
    let (n, rest) = postcard::take_from_bytes::<u32>(rest).ok()?;
    Some((head, bytes.len() - rest.len(), usize::try_from(n).ok()?))
}

/// Encode one record (`len | payload | crc`) of `value` into `out`; returns
/// the bytes used. Used by the host writer and by tests on the firmware side.
pub fn encode_record<T: Serialize>(value: &T, out: &mut [u8]) -> Result<usize, Error> {
    let (prefix, rest) = out.split_at_mut_checked(4).ok_or(Error::Io)?;
    let len = postcard::to_slice(value, rest)
        .map_err(|_| Error::Io)?
        .len();
    let crc = crc32(rest.get(..len).ok_or(Error::Io)?);
    prefix.copy_from_slice(&(len as u32).to_le_bytes());
    rest.get_mut(len..len + 4)
        .ok_or(Error::Io)?
        .copy_from_slice(&crc.to_le_bytes());
    Ok(len + RECORD_OVERHEAD)
}

#[cfg(feature = "std")]
pub use writer::ReplayWriter;

#[cfg(feature = "std")]
mod writer {
    use std::io::Write;

    use super::*;

    /// Writes a replay to any [`Write`]; checks frame size and count.
    #[derive(Debug)]
    pub struct ReplayWriter<W: Write> {
        out: W,
        header: ReplayHeader,
        written: u32,
        buf: std::vec::Vec<u8>,
        last_timestamp: Option<f64>,
    }

    fn io(_: std::io::Error) -> Error {
        Error::Io
    }

    impl<W: Write> ReplayWriter<W> {
        /// Write the magic, version and header for `frame_count` frames of
        /// `camera.width x camera.height` pixels.
        pub fn new(mut out: W, camera: &Camera, frame_count: u32) -> Result<Self, Error> {
            let header = ReplayHeader {
                camera: CameraRecord::from(camera),
                frame_count,
            };
            header.camera.camera()?;
            out.write_all(&MAGIC).map_err(io)?;
            out.write_all(&VERSION.to_le_bytes()).map_err(io)?;
            let mut buf = vec![0u8; header.frame_record_capacity().max(HEADER_PAYLOAD_MAX)];
            let n = encode_record(&header, &mut buf)?;
            out.write_all(&buf[..n]).map_err(io)?;
            Ok(Self {
                out,
                header,
                written: 0,
                buf,
                last_timestamp: None,
            })
        }

        /// Append the next frame; refuses what the reader would refuse
        /// (wrong size, one frame too many, [`Frame::check`]).
        pub fn write_frame(
            &mut self,
            timestamp: f64,
            gt_pose: Option<&Se3>,
            pixels: &[u8],
        ) -> Result<(), Error> {
            let expected = self.header.frame_pixels();
            if pixels.len() != expected as usize {
                return Err(Error::FrameSize {
                    frame: self.written,
                    expected,
                    found: u32::try_from(pixels.len()).unwrap_or(u32::MAX),
                });
            }
            if self.written >= self.header.frame_count {
                return Err(Error::FrameOrder {
                    expected: self.header.frame_count,
                    found: self.written,
                });
            }
            let frame = Frame {
                index: self.written,
                timestamp,
                gt_pose: gt_pose.map(Se3::to_array7),
                pixels,
            };
            frame.check(self.last_timestamp)?;
            let n = encode_record(&frame, &mut self.buf)?;
            self.out.write_all(&self.buf[..n]).map_err(io)?;
            self.last_timestamp = Some(timestamp);
            self.written += 1;
            Ok(())
        }

        /// Flush; fails with [`Error::Truncated`] if fewer frames than
        /// announced were written.
        pub fn finish(mut self) -> Result<W, Error> {
            if self.written != self.header.frame_count {
                return Err(Error::Truncated {
                    record: self.written + 1,
                });
            }
            self.out.flush().map_err(io)?;
            Ok(self.out)
        }
    }
}

#[cfg(test)]
mod tests;
