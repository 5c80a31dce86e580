//! Shared helpers of the cross-crate tests: synthetic replays and the QEMU
//! Cortex-M7 firmware runner.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant, SystemTime};

/// The synthetic wall replay of `firmware_sim::host`.
pub fn synthetic_replay(width: u32, height: u32, frames: u32) -> Vec<u8> {
    firmware_sim::host::synthetic_wall_replay(width, height, frames).expect("synthetic replay")
}

/// A scratch folder for files handed to QEMU.
pub fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    std::fs::create_dir_all(&dir).expect("create scratch dir");
    dir
}

/// The firmware's three inputs in the scratch folder `name`: the replay and
/// the blob written, the telemetry path cleared of an earlier run's output.
pub fn qemu_inputs(name: &str, replay: &[u8], blob: &[u8]) -> (PathBuf, PathBuf, PathBuf) {
    let dir = scratch(name);
    let (rp, bp, tp) = (
        dir.join("seq.replay"),
        dir.join("policy.blob"),
        dir.join("telemetry.bin"),
    );
    std::fs::write(&rp, replay).expect("write replay");
    std::fs::write(&bp, blob).expect("write blob");
    let _ = std::fs::remove_file(&tp);
    (rp, bp, tp)
}

/// Newest modification time of the files under `dir`.
fn newest(dir: &Path) -> Option<SystemTime> {
    let mut best = None;
    for e in std::fs::read_dir(dir).ok()?.flatten() {
        let p = e.path();
        let t = if p.is_dir() {
            newest(&p)
        } else {
            e.metadata().ok()?.modified().ok()
        };
        best = best.max(t);
    }
    best
}

/// The firmware ELF built by `bash firmware-sim/m7/run.sh --build-only`,
/// when it and QEMU are present and the ELF is newer than its sources.
/// Otherwise `None` after printing why, or a panic when `RLVO_REQUIRE_QEMU=1`
/// (CI) so the firmware checks are never skipped silently there.
pub fn firmware_elf() -> Option<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let elf = root.join("target/m7/rlvo-m7.elf");
    let required = std::env::var("RLVO_REQUIRE_QEMU").is_ok_and(|v| v == "1");
    let skip = |why: String| {
        if required {
            panic!("RLVO_REQUIRE_QEMU=1 but {why}");
        }
        eprintln!("skipping QEMU firmware check: {why}");
        None
    };
    if Command::new("qemu-system-arm")
        .arg("--version")
        .output()
        .is_err()
    {
        return skip("qemu-system-arm not found (apt-get install qemu-system-arm)".into());
    }
    let Some(built) = std::fs::metadata(&elf).ok().and_then(|m| m.modified().ok()) else {
        return skip(format!(
            "{} not built (bash firmware-sim/m7/run.sh --build-only)",
            elf.display()
        ));
    };
    for src in [
        "firmware-sim/src",
        "firmware-sim/m7/src",
        "vo-core/src",
        "agent-core/src",
    ] {
        if newest(&root.join(src)).is_some_and(|t| t > built) {
            return skip(format!(
                "{} is older than {src} (bash firmware-sim/m7/run.sh --build-only)",
                elf.display()
            ));
        }
    }
    Some(elf)
}

/// Result of one QEMU run.
pub struct QemuRun {
    /// Exit status (0 or 1 from semihosting).
    pub code: i32,
    /// Everything the firmware printed.
    pub stdout: String,
}

impl QemuRun {
    /// The `error: ...` line the firmware printed, if any.
    pub fn error_line(&self) -> Option<&str> {
        self.stdout.lines().find_map(|l| l.strip_prefix("error: "))
    }
}

/// Run the firmware with `args` (QEMU `-append`); fails the test on a hang.
pub fn run_qemu(elf: &Path, args: &[&Path], limit: Duration) -> QemuRun {
    let append = args
        .iter()
        .map(|p| p.display().to_string())
        .collect::<Vec<_>>()
        .join(" ");
    let mut child = Command::new("qemu-system-arm")
        .args(["-cpu", "cortex-m7", "-machine", "mps2-an500", "-nographic"])
        // instruction counting, as run.sh: deterministic virtual time
        .args(["-icount", "shift=0,align=off,sleep=off"])
        .args(["-semihosting-config", "enable=on,target=native", "-kernel"])
        .arg(elf)
        .args(["-append", &append])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("start qemu-system-arm");
    // drain stdout on a thread so a chatty firmware never blocks on the pipe
    let mut out = child.stdout.take().expect("piped stdout");
    let reader = std::thread::spawn(move || {
        use std::io::Read;
        let mut s = String::new();
        let _ = out.read_to_string(&mut s);
        s
    });
    let start = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().expect("wait for qemu") {
            break s;
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            panic!("firmware did not finish within {limit:?} (hang)");
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let stdout = reader.join().expect("stdout reader");
    QemuRun {
        code: status.code().unwrap_or(-1),
        stdout,
    }
}

/// A shipped agent blob: `models/agent_vo_{kind}.postcard`, `kind`
/// "f32" or "int8".
pub fn shipped_blob(kind: &str) -> Vec<u8> {
    let path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("models/agent_vo_{kind}.postcard"));
    std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}
