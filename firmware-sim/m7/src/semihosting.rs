//! Host file access over ARM semihosting (QEMU `-semihosting-config
//! enable=on,target=native`): the command line, reading the replay and the
//! blob, writing telemetry. The only `unsafe` of the firmware is the
//! semihosting trap itself (`BKPT 0xAB` with a parameter block).

use cortex_m_semihosting::nr;
use firmware_sim::replay::ByteSource;
use firmware_sim::telemetry::TelemetrySink;
use firmware_sim::Error;

/// Longest path accepted (bytes, without the terminating NUL).
const MAX_PATH: usize = 255;

/// The command line QEMU passes (`-kernel FILE -append ARGS` gives
/// `FILE ARGS`), into `buf`; returns the used part.
pub fn command_line(buf: &mut [u8]) -> Result<&str, Error> {
    let mut block = [buf.as_mut_ptr() as usize, buf.len()];
    // SAFETY: the block points at `buf`, which outlives the call; the host
    // writes at most `buf.len()` bytes and stores the length in block[1].
    // passed as a raw mutable pointer: the host writes the length back
    let r = unsafe { cortex_m_semihosting::syscall1(nr::GET_CMDLINE, block.as_mut_ptr() as usize) };
    if r != 0 {
        return Err(Error::Io);
    }
    let len = block[1].min(buf.len());
    let bytes = buf.get(..len).ok_or(Error::Io)?;
    core::str::from_utf8(bytes).map_err(|_| Error::Io)
}

/// An open host file.
pub struct HostFile {
    handle: usize,
}

impl HostFile {
    /// Open `path` in semihosting `mode` (`nr::open::*`).
    fn open_mode(path: &str, mode: usize) -> Result<Self, Error> {
        let mut name = [0u8; MAX_PATH + 1];
        let dst = name.get_mut(..path.len()).ok_or(Error::Io)?;
        dst.copy_from_slice(path.as_bytes());
        let block = [name.as_ptr() as usize, mode, path.len()];
        // SAFETY: `name` is NUL-terminated and lives across the call.
        let handle = unsafe { cortex_m_semihosting::syscall(nr::OPEN, &block) };
        if handle == usize::MAX {
            return Err(Error::Io);
        }
        Ok(Self { handle })
    }

    /// Open for binary reading.
    pub fn open_read(path: &str) -> Result<Self, Error> {
        Self::open_mode(path, nr::open::R_BINARY)
    }

    /// Create / truncate for binary writing.
    pub fn create(path: &str) -> Result<Self, Error> {
        Self::open_mode(path, nr::open::W_TRUNC_BINARY)
    }

    /// Read the whole file (the agent blob) into `buf`;
    /// [`Error::BlobTooLarge`] if it does not fit. Returns the length.
    pub fn read_all(&mut self, buf: &mut [u8]) -> Result<usize, Error> {
        let mut done = 0;
        loop {
            let Some(rest) = buf.get_mut(done..) else {
                return Err(Error::Io);
            };
            if rest.is_empty() {
                // full: anything left means the file is too large
                let mut probe = [0u8; 1];
                if self.read(&mut probe)? == 0 {
                    return Ok(done);
                }
                return Err(Error::BlobTooLarge {
                    needed: u32::try_from(done + 1).unwrap_or(u32::MAX),
                    capacity: u32::try_from(buf.len()).unwrap_or(u32::MAX),
                });
            }
            let n = self.read(rest)?;
            if n == 0 {
                return Ok(done);
            }
            done += n;
        }
    }

    /// Read up to `buf.len()` bytes; returns how many were read.
    pub fn read(&mut self, buf: &mut [u8]) -> Result<usize, Error> {
        if buf.is_empty() {
            return Ok(0);
        }
        let block = [self.handle, buf.as_mut_ptr() as usize, buf.len()];
        // SAFETY: the host writes at most `buf.len()` bytes into `buf`.
        let not_read = unsafe { cortex_m_semihosting::syscall(nr::READ, &block) };
        if not_read > buf.len() {
            return Err(Error::Io);
        }
        Ok(buf.len() - not_read)
    }

    /// Write all of `data`.
    pub fn write_all(&mut self, data: &[u8]) -> Result<(), Error> {
        if data.is_empty() {
            return Ok(());
        }
        let block = [self.handle, data.as_ptr() as usize, data.len()];
        // SAFETY: the host reads `data.len()` bytes from `data`.
        let not_written = unsafe { cortex_m_semihosting::syscall(nr::WRITE, &block) };
        if not_written != 0 {
            return Err(Error::Io);
        }
        Ok(())
    }
}

impl Drop for HostFile {
    fn drop(&mut self) {
        let block = [self.handle];
        // SAFETY: closes the handle this value owns.
        unsafe { cortex_m_semihosting::syscall(nr::CLOSE, &block) };
    }
}

impl ByteSource for HostFile {
    fn read_exact(&mut self, buf: &mut [u8]) -> Result<bool, Error> {
        let mut done = 0;
        while let Some(rest) = buf.get_mut(done..) {
            if rest.is_empty() {
                return Ok(true);
            }
            let n = self.read(rest)?;
            if n == 0 {
                return Ok(false);
            }
            done += n;
        }
        Ok(true)
    }
}

impl TelemetrySink for HostFile {
    fn send(&mut self, frame: &[u8]) -> Result<(), Error> {
        self.write_all(frame)
    }
}
