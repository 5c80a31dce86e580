//! rlvo onboard loop on an emulated Cortex-M7 (QEMU mps2-an500).
//!
//! Command line (QEMU `-append`): `REPLAY BLOB [TELEMETRY_OUT] [NAME=VALUE
//! ...]` (VO settings by `vo_core::Config::set` name). The agent
//! blob is programmed once into the model flash partition (over
//! semihosting, as a flasher writes it) and read there in place: int8 by
//! default (the shipped `models/agent_vo_int8.postcard`; its weights are
//! used in flash, only its f32 constants are decoded into RAM), folded f32
//! with the cargo feature `f32` (decoded and folded into RAM); a blob of
//! the other kind is refused with `Blob(WrongQuantisation)`. The replay is
//! streamed frame by frame over semihosting, each frame's pixels straight
//! into the VO's next pyramid, as a camera's DMA would write them (no frame
//! buffer). The same `firmware_sim::firmware::Firmware` loop as on the host
//! runs each frame; a text report goes to stdout and the telemetry (COBS-framed
//! postcard) to `TELEMETRY_OUT`. Exit code 0 on success, 1 on any error,
//! printed as `error: <Debug of firmware_sim::Error>` (a fault, too:
//! `HardFault`, never a hang).
//!
//! Memory: an STM32H743-class map (`memory-h743.x`): the image in flash
//! bank 1, the blob in bank 2, the stack in DTCM, the VO's state and
//! pyramids in AXI SRAM (the VO built in its static slot), the int8 model's
//! f32 constants in D2 SRAM. Cost: under QEMU
//! `-icount shift=0` every instruction advances virtual time by 1 ns, so
//! SysTick ticks count instructions ([`clock::INSN_PER_TICK`]); the report
//! lines give instructions per stage.
#![no_std]
#![no_main]

mod clock;
mod semihosting;
mod stack;

use core::mem::MaybeUninit;
use core::ptr::addr_of_mut;

use cortex_m as _;
use cortex_m_rt::{entry, exception};
use cortex_m_semihosting::{debug, hprintln};
use firmware_sim::firmware::{
    init_vo, write_frame_line_insn, write_totals_line_insn, Firmware, POLICY_STACK_BYTES,
    STORAGE_BYTES, VO_STATE_BYTES,
};
use firmware_sim::replay::{ReplayReader, FRAME_HEAD_MAX};
use firmware_sim::telemetry::TelemetrySink;
use firmware_sim::Error;
use vo_core::{Config, Vo};

use semihosting::HostFile;

#[cfg(not(feature = "f32"))]
mod model {
    //! The int8 policy: its weights read in place from the blob in flash,
    //! only the f32 constants decoded into RAM.
    use agent_core::int8::INT8_BLOB_MAX_LEN;
    use agent_core::{Int8Params, ModelInt8View};
    use core::mem::MaybeUninit;
    use core::ptr::addr_of_mut;
    use firmware_sim::Error;

    /// The network the loop runs.
    pub type Model = ModelInt8View<'static>;
    /// Largest blob this image accepts.
    pub const BLOB_MAX_LEN: usize = INT8_BLOB_MAX_LEN;
    /// "int8" or "f32".
    pub const KIND: &str = "int8";
    /// The blob kind this image runs.
    pub const QUANT: agent_core::Quantisation = agent_core::Quantisation::Int8;
    /// Bytes of the static model memory (the f32 constants; the weights
    /// stay in flash).
    pub const BYTES: usize = core::mem::size_of::<Int8Params>();

    /// In D2 SRAM (NOLOAD: zeroed by `crate::zero_sram12` at start-up).
    #[link_section = ".sram12.model"]
    static mut PARAMS: MaybeUninit<Int8Params> = MaybeUninit::uninit();

    /// Check `blob` (in flash), decode its f32 constants into the static
    /// memory, and return the network over the blob's weight bytes.
    #[inline(never)]
    pub fn load(blob: &'static [u8]) -> Result<&'static Model, Error> {
        // SAFETY: called once at start-up (single-threaded), the only borrow
        // of PARAMS, after `zero_sram12` cleared its bytes. All-zero bytes
        // are a valid Int8Params: it holds only integers, floats, arrays of
        // them and the field-less enum `Quantisation`, whose first variant
        // has discriminant 0.
        let params = unsafe { (*addr_of_mut!(PARAMS)).assume_init_mut() };
        let view = agent_core::view_int8(blob, params).map_err(Error::Blob)?;
        let slot = cortex_m::singleton!(: Model = view).ok_or(Error::Io)?;
        Ok(slot)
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
    pub fn load(blob: &'static [u8]) -> Result<&'static FoldedF32, Error> {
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

/// Bytes of the model flash partition (flash bank 2; the whole bank).
const MODEL_FLASH_BYTES: usize = 1 << 20;
const _: () = assert!(model::BLOB_MAX_LEN <= MODEL_FLASH_BYTES);

/// The VO's pyramid storage.
static mut STORAGE: [u8; STORAGE_BYTES] = [0; STORAGE_BYTES];
/// The model partition of flash (NOLOAD: never copied to RAM).
#[link_section = ".model_flash"]
static mut MODEL_FLASH: MaybeUninit<[u8; MODEL_FLASH_BYTES]> = MaybeUninit::uninit();

extern "C" {
    // regions.x: bounds of the .sram12 output section
    static mut __ssram12: u32;
    static mut __esram12: u32;
}

/// Zero D2 SRAM's statics (the int8 model's constants): cortex-m-rt
/// only zeroes .bss. Called first thing, before any of them is borrowed.
fn zero_sram12() {
    let start = addr_of_mut!(__ssram12) as *mut u8;
    let end = addr_of_mut!(__esram12) as *mut u8;
    let len = (end as usize).saturating_sub(start as usize);
    // SAFETY: [__ssram12, __esram12) is the .sram12 section (regions.x),
    // RAM owned by the statics placed there, none of which is borrowed yet.
    unsafe { core::ptr::write_bytes(start, 0, len) };
}

/// Program `file` into the model partition as a flasher would (erase to
/// 0xFF, write), and return the programmed part, read in place from then
/// on. A blob larger than the partition is refused.
fn program_model_flash(file: &mut HostFile) -> Result<&'static [u8], Error> {
    let part = addr_of_mut!(MODEL_FLASH) as *mut u8;
    // SAFETY: MODEL_FLASH is the .model_flash section (MODELFLASH region,
    // writable under QEMU like a flash controller's programming window),
    // erased here once at start-up before its only borrow below.
    let part: &'static mut [u8] = unsafe {
        core::ptr::write_bytes(part, 0xFF, MODEL_FLASH_BYTES);
        core::slice::from_raw_parts_mut(part, MODEL_FLASH_BYTES)
    };
    let len = file.read_all(part)?;
    let part: &'static [u8] = part;
    part.get(..len).ok_or(Error::Io)
}
/// The VO's state; built in place once at start-up.
static mut VO: MaybeUninit<Vo<&'static mut [u8]>> = MaybeUninit::uninit();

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

fn run() -> Result<(), Error> {
    let mut cmd_buf = [0u8; 1024];
    let cmd = semihosting::command_line(&mut cmd_buf)?;
    // the first word is the kernel image itself
    let mut args = cmd.split_ascii_whitespace().skip(1);
    let replay_path = args.next().ok_or(Error::Io)?;
    let blob_path = args.next().ok_or(Error::Io)?;
    // then the telemetry file and `NAME=VALUE` VO settings (`Config::set`
    // on the defaults sized for the replay's frames, for cost experiments;
    // the parity runs use the sized defaults), any order
    let mut settings: heapless::Vec<(&str, f64), 16> = heapless::Vec::new();
    let mut telemetry = None;
    for arg in args {
        match arg.split_once('=') {
            Some((name, value)) => {
                let v: f64 = value
                    .parse()
                    .map_err(|_| Error::Vo(vo_core::Error::InvalidConfig))?;
                settings
                    .push((name, v))
                    .map_err(|_| Error::Vo(vo_core::Error::InvalidConfig))?;
            }
            None => telemetry = Some(arg),
        }
    }
    let mut sink = Sink(match telemetry {
        Some(p) => Some(HostFile::create(p)?),
        None => None,
    });

    // SAFETY: single-threaded start-up; each static is borrowed exactly once
    // here and the borrows live for the rest of the program.
    let (storage, vo_slot) = unsafe { (&mut *addr_of_mut!(STORAGE), &mut *addr_of_mut!(VO)) };

    // flash bank 2: program the blob, then read it there in place (the blob
    // itself is never copied to RAM)
    let mut blob_file = HostFile::open_read(blob_path)?;
    let blob = program_model_flash(&mut blob_file)?;
    let blob_len = blob.len();
    // a blob of the other kind: say so, whatever its size
    if let Some(q) = firmware_sim::firmware::peek_quantisation(blob) {
        if q != model::QUANT {
            return Err(Error::Blob(agent_core::Error::WrongQuantisation));
        }
    }
    if blob_len > model::BLOB_MAX_LEN {
        return Err(Error::BlobTooLarge {
            needed: u32::try_from(blob_len).unwrap_or(u32::MAX),
            capacity: u32::try_from(model::BLOB_MAX_LEN).unwrap_or(u32::MAX),
        });
    }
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
    let mut config = Config::for_image(camera.width, camera.height);
    for &(name, v) in &settings {
        config.set(name, v).map_err(vo_core::Error::from)?;
        hprintln!("config: {} = {}", name, v);
    }
    let vo = init_vo(vo_slot, camera, config, storage)?;
    let mut fw = Firmware::new(vo, model);
    let (init_stack, _) = stack::peak();
    stack::paint();

    let mut clock = clock::SysTickClock::start().ok_or(Error::Io)?;
    // the method's check: a loop of known length, counted by the clock
    let (loop_insn, counted) = clock::calibrate(&mut clock);
    hprintln!(
        "clock: SysTick x {} = instructions under QEMU -icount shift=0 \
         (check: a {}-instruction loop counted {})",
        clock::INSN_PER_TICK,
        loop_insn,
        counted
    );
    let mut line: heapless::String<320> = heapless::String::new();
    let totals = fw.run(&mut reader, &mut clock, &mut sink, |r| {
        line.clear();
        // a line longer than the buffer is cut, never an error
        let _ = write_frame_line_insn(&mut line, r, clock::INSN_PER_TICK);
        hprintln!("{}", line.as_str());
    })?;
    line.clear();
    let _ = write_totals_line_insn(&mut line, &totals, clock::INSN_PER_TICK);
    hprintln!("{}", line.as_str());
    let (loop_stack, stack_size) = stack::peak();
    hprintln!(
        "memory: VO state {} B, VO storage {} B, model {} B ({}), frame buffer {} B \
         (a record head on the stack; the pixels go into the VO storage), blob {} B in \
         flash, policy working memory {} B on the stack; stack peak \
         {} B loading the model, {} B at start-up, {} B in the loop (of {} B)",
        VO_STATE_BYTES,
        STORAGE_BYTES,
        model::BYTES,
        model::KIND,
        FRAME_HEAD_MAX,
        blob_len,
        POLICY_STACK_BYTES,
        model_stack,
        init_stack,
        loop_stack,
        stack_size
    );
    Ok(())
}

#[entry]
fn main() -> ! {
    zero_sram12();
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

/// A fault (a bad access, a stack overflow past DTCM) ends the run with
/// status 1 like any error, so a caller never waits on a hung emulator.
#[exception]
unsafe fn HardFault(frame: &cortex_m_rt::ExceptionFrame) -> ! {
    hprintln!("error: HardFault at pc {:#010x}", frame.pc());
    debug::exit(debug::EXIT_FAILURE);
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
