//! The three places the loop runs: the host (this process) and the two firmware images under QEMU.

use fw_common::Platform;
use std::fmt;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The host platform: collects the trace, counts nothing.
#[derive(Debug, Default)]
pub struct HostPlatform {
    /// The trace bytes written so far.
    pub out: Vec<u8>,
}

impl Platform for HostPlatform {
    fn write(&mut self, bytes: &[u8]) {
        self.out.extend_from_slice(bytes);
    }
    fn counter(&mut self) -> u64 {
        0
    }
    fn paint_stack(&mut self) {}
    fn stack_used(&mut self) -> u32 {
        0
    }
}

/// Runs a suite on the host through the same `fw_common::run_suite` the firmware runs; returns the trace and the
/// exit status.
pub fn run_host(suite: &[u8]) -> (String, u8) {
    let parsed = fw_common::input::Suite::parse(suite);
    let cap = parsed.map_or(0, |s| s.max_params as usize);
    let coop_cap = parsed.map_or(0, |s| s.max_coop as usize);
    let mut params = vec![0.0f32; cap];
    let (mut next, mut reward, mut reward_q16) = (vec![0u8; coop_cap], vec![0.0f32; coop_cap], vec![0i32; coop_cap]);
    let mut p = HostPlatform::default();
    let coop = fw_common::CoopBuffers { next: &mut next, reward: &mut reward, reward_q16: &mut reward_q16 };
    let status = fw_common::run_suite(suite, &mut params, coop, &mut p);
    (String::from_utf8_lossy(&p.out).into_owned(), status)
}

/// An emulated controller.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Target {
    /// Cortex-M4F, hardware single-precision float: `thumbv7em-none-eabihf` on QEMU `mps2-an386`.
    CortexM4f,
    /// RV32IMAC, software float: `riscv32imac-unknown-none-elf` on QEMU `virt`.
    Rv32,
}

/// Why a firmware run failed.
#[derive(Debug)]
pub enum TargetError {
    /// The emulator is not installed.
    QemuMissing(&'static str),
    /// Building the image failed (cargo's output attached).
    Build(String),
    /// An I/O error starting a process or copying a file.
    Io(String, std::io::Error),
    /// The image ran but exited with a failure status or was killed.
    Run {
        /// Exit status (124 = timed out).
        status: Option<i32>,
        /// What the image and QEMU printed.
        stdout: String,
        /// QEMU's stderr.
        stderr: String,
    },
}

impl fmt::Display for TargetError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            TargetError::QemuMissing(q) => write!(f, "{q} is not installed (bash firmware-sim/ci.sh --install)"),
            TargetError::Build(out) => write!(f, "firmware build failed:\n{out}"),
            TargetError::Io(what, e) => write!(f, "{what}: {e}"),
            TargetError::Run { status, stdout, stderr } => {
                let tail: Vec<&str> = stdout.lines().rev().take(5).collect();
                write!(f, "firmware exited with {status:?}; stderr: {stderr}; last lines: {tail:?}")
            }
        }
    }
}

impl std::error::Error for TargetError {}

/// The directory of the firmware crates.
pub fn targets_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("targets")
}

/// Where generated suites, traces and image copies go.
pub fn generated_dir() -> PathBuf {
    targets_dir().join("generated")
}

impl Target {
    /// Both targets.
    pub const ALL: [Target; 2] = [Target::CortexM4f, Target::Rv32];

    /// Short name, also the crate's directory under `targets/`.
    pub fn name(self) -> &'static str {
        match self {
            Target::CortexM4f => "cortex-m4f",
            Target::Rv32 => "rv32",
        }
    }

    /// A target by name.
    pub fn from_name(name: &str) -> Option<Target> {
        Target::ALL.into_iter().find(|t| t.name() == name)
    }

    /// The Rust target triple.
    pub fn triple(self) -> &'static str {
        match self {
            Target::CortexM4f => "thumbv7em-none-eabihf",
            Target::Rv32 => "riscv32imac-unknown-none-elf",
        }
    }

    /// The emulator binary.
    pub fn qemu(self) -> &'static str {
        match self {
            Target::CortexM4f => "qemu-system-arm",
            Target::Rv32 => "qemu-system-riscv32",
        }
    }

    /// The emulator's arguments before `-kernel`: the machine, semihosting, and `-icount shift=10` (instructions
    /// are counted from the virtual clock on the M4F and from `minstret` on RV32).
    pub fn qemu_args(self) -> Vec<&'static str> {
        let machine: &[&str] = match self {
            Target::CortexM4f => &["-cpu", "cortex-m4", "-machine", "mps2-an386"],
            Target::Rv32 => &["-machine", "virt", "-bios", "none"],
        };
        let common = [
            "-nographic",
            "-monitor",
            "none",
            "-serial",
            "none",
            "-semihosting-config",
            "enable=on,target=native",
            "-icount",
            "shift=10",
        ];
        machine.iter().copied().chain(common).collect()
    }

    /// True when the emulator can be started.
    pub fn qemu_available(self) -> bool {
        Command::new(self.qemu()).arg("--version").output().is_ok_and(|o| o.status.success())
    }

    /// The firmware crate's directory.
    pub fn crate_dir(self) -> PathBuf {
        targets_dir().join(self.name())
    }

    /// Builds the image with `suite` built in (release profile) and returns a copy of the ELF next to the suite
    /// (`<suite>.<target>.elf`), so that later builds for other suites do not change it. Builds are serialised by a
    /// lock file: the firmware crates share one target directory.
    pub fn build(self, suite: &Path) -> Result<PathBuf, TargetError> {
        let target_dir = targets_dir().join("target");
        std::fs::create_dir_all(&target_dir).map_err(|e| TargetError::Io(target_dir.display().to_string(), e))?;
        let lock_path = target_dir.join(".firmware-sim-build.lock");
        let lock =
            std::fs::File::create(&lock_path).map_err(|e| TargetError::Io(lock_path.display().to_string(), e))?;
        lock.lock().map_err(|e| TargetError::Io(lock_path.display().to_string(), e))?;
        let suite = std::fs::canonicalize(suite).map_err(|e| TargetError::Io(suite.display().to_string(), e))?;
        let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
        let mut cmd = Command::new(cargo);
        cmd.current_dir(self.crate_dir())
            .args(["build", "--release", "--quiet", "--target-dir"])
            .arg(&target_dir)
            .env("FW_SUITE", &suite);
        // The image's flags come from its own .cargo/config.toml; an outer build's must not leak in.
        for var in [
            "RUSTFLAGS",
            "CARGO_ENCODED_RUSTFLAGS",
            "CARGO_BUILD_RUSTFLAGS",
            "CARGO_BUILD_TARGET",
            "CARGO_TARGET_DIR",
            "CARGO_BUILD_TARGET_DIR",
            "CARGO_MANIFEST_DIR",
            "CARGO_PRIMARY_PACKAGE",
        ] {
            cmd.env_remove(var);
        }
        let out = cmd.output().map_err(|e| TargetError::Io("cargo build".into(), e))?;
        if !out.status.success() {
            return Err(TargetError::Build(String::from_utf8_lossy(&out.stderr).into_owned()));
        }
        let elf = target_dir.join(self.triple()).join("release").join(format!("fw-{}", self.name()));
        let copy = suite.with_extension(format!("{}.elf", self.name()));
        std::fs::copy(&elf, &copy).map_err(|e| TargetError::Io(elf.display().to_string(), e))?;
        drop(lock);
        Ok(copy)
    }

    /// Runs an image under QEMU (killed after `timeout_s` seconds) and returns its trace.
    pub fn run(self, elf: &Path, timeout_s: u32) -> Result<String, TargetError> {
        if !self.qemu_available() {
            return Err(TargetError::QemuMissing(self.qemu()));
        }
        let out = Command::new("timeout")
            .arg(timeout_s.to_string())
            .arg(self.qemu())
            .args(self.qemu_args())
            .arg("-kernel")
            .arg(elf)
            .output()
            .map_err(|e| TargetError::Io(format!("timeout {}", self.qemu()), e))?;
        let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
        if !out.status.success() {
            return Err(TargetError::Run {
                status: out.status.code(),
                stdout,
                stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
            });
        }
        Ok(stdout)
    }
}
