//! rlvo onboard loop on an emulated Cortex-M7 (QEMU mps2-an500).
//!
//! Command line (QEMU `-append`): `REPLAY BLOB [TELEMETRY_OUT]`. The agent
//! blob is read once into a static buffer (standing in for flash) and
//! decoded into the static model; the replay is streamed frame by frame over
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

use agent_core::blob::F32_BLOB_MAX_LEN;
use agent_core::ModelF32;
use cortex_m as _;
use cortex_m_rt::entry;
use cortex_m_semihosting::{debug, hprintln};
use firmware_sim::firmware::{
    load_blob_f32, write_frame_line, write_totals_line, Firmware, FRAME_BUF_BYTES, STORAGE_BYTES,
};
use firmware_sim::replay::ReplayReader;
use firmware_sim::telemetry::TelemetrySink;
use firmware_sim::Error;
use vo_core::Config;

use semihosting::HostFile;

/// The camera driver's frame buffer.
static mut FRAME_BUF: [u8; FRAME_BUF_BYTES] = [0; FRAME_BUF_BYTES];
/// The VO's pyramid storage.
static mut STORAGE: [u8; STORAGE_BYTES] = [0; STORAGE_BYTES];
/// The weight blob as it would sit in flash.
static mut BLOB: [u8; F32_BLOB_MAX_LEN] = [0; F32_BLOB_MAX_LEN];
/// The decoded policy (uninitialised, so it takes no flash for an initialiser).
static mut MODEL: MaybeUninit<ModelF32> = MaybeUninit::uninit();
/// The loop state (VO, observation); written once at start-up.
static mut FIRMWARE: MaybeUninit<Firmware<'static, ModelF32>> = MaybeUninit::uninit();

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

// The two start-up steps build large values (the model, the VO state) by
// value; in their own frames, which are popped before the loop, so the loop's
// stack peak is the loop's own.

/// Zero the static model and decode the blob into it.
#[inline(never)]
fn init_model(
    slot: &'static mut MaybeUninit<ModelF32>,
    blob: &[u8],
) -> Result<&'static ModelF32, Error> {
    let model = slot.write(ModelF32::zeroed());
    load_blob_f32(blob, model)?;
    Ok(model)
}

/// Build the loop state in its static slot.
#[inline(never)]
fn init_firmware(
    slot: &'static mut MaybeUninit<Firmware<'static, ModelF32>>,
    camera: vo_core::Camera,
    storage: &'static mut [u8],
    model: &'static ModelF32,
) -> Result<&'static mut Firmware<'static, ModelF32>, Error> {
    let fw = Firmware::new(camera, Config::default(), storage, model)?;
    Ok(slot.write(fw))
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
    let (frame_buf, storage, blob, model, slot) = unsafe {
        (
            &mut *addr_of_mut!(FRAME_BUF),
            &mut *addr_of_mut!(STORAGE),
            &mut *addr_of_mut!(BLOB),
            &mut *addr_of_mut!(MODEL),
            &mut *addr_of_mut!(FIRMWARE),
        )
    };

    // "flash": the blob file, then decode it into the static model
    let mut blob_file = HostFile::open_read(blob_path)?;
    let blob_len = blob_file.read_all(blob)?;
    let blob = blob.get(..blob_len).ok_or(Error::Io)?;
    let model = init_model(model, blob)?;

    let mut reader = ReplayReader::open(HostFile::open_read(replay_path)?)?;
    let header = *reader.header();
    let camera = reader.camera()?;
    hprintln!(
        "replay: {}x{}, {} frames; blob {} bytes",
        camera.width,
        camera.height,
        header.frame_count,
        blob_len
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
        "memory: state {} B, VO storage {} B, model {} B, blob buffer {} B, frame buffer {} B; \
         stack peak {} B at start-up, {} B in the loop (of {} B)",
        Firmware::<ModelF32>::STATE_BYTES,
        STORAGE_BYTES,
        core::mem::size_of::<ModelF32>(),
        F32_BLOB_MAX_LEN,
        FRAME_BUF_BYTES,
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
