//! rlvo onboard loop on an emulated Cortex-M7 (QEMU mps2-an500).
//!
//! Command line (QEMU `-append`): `REPLAY BLOB [TELEMETRY_OUT]`. The agent
//! blob is read once into a static buffer (standing in for flash) and
//! decoded into the static model: int8 by default (the shipped
//! `models/agent_vo_int8.postcard`), folded f32 with the cargo feature
//! `f32`; a blob of the other kind is refused with
//! `Blob(WrongQuantisation)`; the replay is streamed frame by frame over
//! semihosting into one static frame buffer, as from a camera driver. The
//! same `firmware_sim::firmware::Firmware` loop as on the host runs each
//! frame; a text report goes to stdout and the telemetry (COBS-framed
//! postcard) to `TELEMETRY_OUT`. Exit code 0 on success, 1 on any error,
//! printed as `error: <Debug of firmware_sim::Error>`.
#![no_std]
#![no_main]

mod clock;
mod semihosting;
mod stack;

use core::mem::MaybeUninit;
use core::ptr::addr_of_mut;

use cortex_m as _;
use cortex_m_rt::entry;
use cortex_m_semihosting::{debug, hprintln};
use firmware_sim::firmware::{
    write_frame_line, write_totals_line, Firmware, FRAME_BUF_BYTES, STORAGE_BYTES,
};
use firmware_sim::replay::ReplayReader;
use firmware_sim::telemetry::TelemetrySink;
use firmware_sim::Error;
use vo_core::Config;

use semihosting::HostFile;

#[cfg(not(feature = "f32"))]
mod model {
    //! The int8 policy: decoded straight from the blob.
    use agent_core::int8::INT8_BLOB_MAX_LEN;
    use agent_core::ModelInt8;
    use core::mem::MaybeUninit;
    use core::ptr::addr_of_mut;
    use firmware_sim::Error;

    /// The network the loop runs.
    pub type Model = ModelInt8;
    /// Largest blob this image accepts.
    pub const BLOB_MAX_LEN: usize = INT8_BLOB_MAX_LEN;
    /// "int8" or "f32".
    pub const KIND: &str = "int8";
    /// The blob kind this image runs.
    pub const QUANT: agent_core::Quantisation = agent_core::Quantisation::Int8;
    /// Bytes of the static model memory.
    pub const BYTES: usize = core::mem::size_of::<ModelInt8>();

    /// All zero bytes (so in .bss: no flash, no start-up copy).
    static mut MODEL: MaybeUninit<ModelInt8> = MaybeUninit::zeroed();

    /// Decode `blob` into the static model, in place.
    #[inline(never)]
    pub fn load(blob: &[u8]) -> Result<&'static ModelInt8, Error> {
        // SAFETY: called once at start-up (single-threaded), the only borrow
        // of MODEL. All-zero bytes are a valid ModelInt8: it holds only
        // integers, floats, arrays of them and the field-less enum
        // `Quantisation`, whose first variant has discriminant 0.
        let model = unsafe { (*addr_of_mut!(MODEL)).assume_init_mut() };
        firmware_sim::firmware::load_blob_int8(blob, model)?;
        Ok(model)
    }
}

#[cfg(feature = "f32")]
mod model {
    //! The folded f32 policy: the blob decodes into the unfolded model
    //! (working memory), which is folded into the network the loop runs.
    use agent_core::blob::F32_BLOB_MAX_LEN;
    use agent_core::{FoldedF32, ModelF32};
    use core::mem::MaybeUninit;
    use core::ptr::addr_of_mut;
    use firmware_sim::Error;

    /// The network the loop runs.
    pub type Model = FoldedF32;
    /// Largest blob this image accepts.
    pub const BLOB_MAX_LEN: usize = F32_BLOB_MAX_LEN;
    /// "int8" or "f32".
    pub const KIND: &str = "f32";
    /// The blob kind this image runs.
    pub const QUANT: agent_core::Quantisation = agent_core::Quantisation::F32;
    /// Bytes of the static model memory (unfolded + folded).
    pub const BYTES: usize = core::mem::size_of::<ModelF32>() + core::mem::size_of::<FoldedF32>();

    /// All zero bytes (so in .bss: no flash, no start-up copy).
    static mut RAW: MaybeUninit<ModelF32> = MaybeUninit::zeroed();
    /// All zero bytes (so in .bss).
    static mut FOLDED: MaybeUninit<FoldedF32> = MaybeUninit::zeroed();

    /// Decode `blob` and fold it, both in their static memory.
    #[inline(never)]
    pub fn load(blob: &[u8]) -> Result<&'static FoldedF32, Error> {
        // SAFETY: called once at start-up (single-threaded), the only
        // borrows of RAW and FOLDED. All-zero bytes are valid values of
        // both: integers, floats, arrays of them and the field-less enum
        // `Quantisation`, whose first variant has discriminant 0.
        let (raw, folded) = unsafe {
            (
                (*addr_of_mut!(RAW)).assume_init_mut(),
                (*addr_of_mut!(FOLDED)).assume_init_mut(),
            )
        };
        firmware_sim::firmware::load_blob_folded(blob, raw, folded)?;
        Ok(folded)
    }
}

use model::Model;

/// The camera driver's frame buffer.
static mut FRAME_BUF: [u8; FRAME_BUF_BYTES] = [0; FRAME_BUF_BYTES];
/// The VO's pyramid storage.
static mut STORAGE: [u8; STORAGE_BYTES] = [0; STORAGE_BYTES];
/// The weight blob as it would sit in flash.
static mut BLOB: [u8; model::BLOB_MAX_LEN] = [0; model::BLOB_MAX_LEN];
/// The loop state (VO, observation); written once at start-up.
static mut FIRMWARE: MaybeUninit<Firmware<'static, Model>> = MaybeUninit::uninit();

/// Telemetry to a host file, or nowhere.
struct Sink(Option<HostFile>);

impl TelemetrySink for Sink {
    fn send(&mut self, frame: &[u8]) -> Result<(), Error> {
        match &mut self.0 {
            Some(f) => f.write_all(frame),
            None => Ok(()),
        }
    }
}

/// Build the loop state in its static slot. `Vo::new` returns the VO by
/// value, so its state passes through this (popped) frame once.
#[inline(never)]
fn init_firmware(
    slot: &'static mut MaybeUninit<Firmware<'static, Model>>,
    camera: vo_core::Camera,
    storage: &'static mut [u8],
    model: &'static Model,
) -> Result<&'static mut Firmware<'static, Model>, Error> {
    Firmware::init_in(slot, camera, Config::default(), storage, model)
}

fn run() -> Result<(), Error> {
    let mut cmd_buf = [0u8; 1024];
    let cmd = semihosting::command_line(&mut cmd_buf)?;
    // the first word is the kernel image itself
    let mut args = cmd.split_ascii_whitespace().skip(1);
    let replay_path = args.next().ok_or(Error::Io)?;
    let blob_path = args.next().ok_or(Error::Io)?;
    let mut sink = Sink(match args.next() {
        Some(p) => Some(HostFile::create(p)?),
        None => None,
    });

    // SAFETY: single-threaded start-up; each static is borrowed exactly once
    // here and the borrows live for the rest of the program.
    let (frame_buf, storage, blob, slot) = unsafe {
        (
            &mut *addr_of_mut!(FRAME_BUF),
            &mut *addr_of_mut!(STORAGE),
            &mut *addr_of_mut!(BLOB),
            &mut *addr_of_mut!(FIRMWARE),
        )
    };

    // "flash": the blob file, then decode it into the static model
    let mut blob_file = HostFile::open_read(blob_path)?;
    let blob_len = match blob_file.read_all(blob) {
        Ok(n) => n,
        // larger than this image's blob buffer: name the likely cause (a
        // blob of the other kind, read from its header) when it is that
        Err(e) => {
            return Err(match firmware_sim::firmware::peek_quantisation(blob) {
                Some(q) if q != model::QUANT => Error::Blob(agent_core::Error::WrongQuantisation),
                _ => e,
            })
        }
    };
    let blob = blob.get(..blob_len).ok_or(Error::Io)?;
    let model = model::load(blob)?;
    let (model_stack, _) = stack::peak();

    let mut reader = ReplayReader::open(HostFile::open_read(replay_path)?)?;
    let header = *reader.header();
    let camera = reader.camera()?;
    hprintln!(
        "replay: {}x{}, {} frames; blob {} bytes ({})",
        camera.width,
        camera.height,
        header.frame_count,
        blob_len,
        model::KIND
    );
    let fw = init_firmware(slot, camera, storage, model)?;
    let (init_stack, _) = stack::peak();
    stack::paint();

    let mut clock = clock::SysTickClock::start().ok_or(Error::Io)?;
    let mut line: heapless::String<256> = heapless::String::new();
    let totals = fw.run(&mut reader, frame_buf, &mut clock, &mut sink, |r| {
        line.clear();
        // a line longer than the buffer is cut, never an error
        let _ = write_frame_line(&mut line, r, clock::TICKS_PER_US);
        hprintln!("{}", line.as_str());
    })?;
    line.clear();
    let _ = write_totals_line(&mut line, &totals, clock::TICKS_PER_US);
    hprintln!("{}", line.as_str());
    let (loop_stack, stack_size) = stack::peak();
    hprintln!(
        "memory: state {} B, VO storage {} B, model {} B ({}), blob buffer {} B, frame buffer {} B; \
         stack peak {} B loading the model, {} B at start-up, {} B in the loop (of {} B)",
        Firmware::<Model>::STATE_BYTES,
        STORAGE_BYTES,
        model::BYTES,
        model::KIND,
        model::BLOB_MAX_LEN,
        FRAME_BUF_BYTES,
        model_stack,
        init_stack,
        loop_stack,
        stack_size
    );
    Ok(())
}

#[entry]
fn main() -> ! {
    stack::paint();
    match run() {
        Ok(()) => {
            hprintln!("ok");
            debug::exit(debug::EXIT_SUCCESS);
        }
        Err(e) => {
            hprintln!("error: {:?}", e);
            debug::exit(debug::EXIT_FAILURE);
        }
    }
    loop {
        cortex_m::asm::wfi();
    }
}

#[panic_handler]
fn panic(info: &core::panic::PanicInfo) -> ! {
    hprintln!("panic: {}", info);
    debug::exit(debug::EXIT_FAILURE);
    loop {
        cortex_m::asm::wfi();
    }
}
