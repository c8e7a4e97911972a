//! Live virtual devices on pseudo-terminals. Each device is a thread that
//! runs a virtual board (the real firmware loop on emulated parts) in real
//! time behind a pty master; the host opens the slave path with tokio-serial
//! exactly as it opens a USB serial port. A stable symlink per device (e.g.
//! `/tmp/gonio-sim-1234/forearm`) follows the device across unplug/replug.
//!
//! A pty has no baud rate and does not pace data, so the device paces its
//! output at the UART's 460800 baud itself (46 bytes per millisecond).
//! Faults for tests: dropped bytes, bit flips, a stalled device (no output,
//! no answers), unplugging (the master closes: the host's reads end),
//! replugging (a new pty behind the same symlink), a reboot.

use std::collections::VecDeque;
use std::ffi::CStr;
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use gonio_firmware::emulator::{VirtualEncoderBoard, VirtualImuBoard};

use super::arm::{Arm, Segment};
use super::imu::{ImuModel, SensorErrors};
use super::rng::Rng;

/// 460800 baud, 10 bits per byte.
pub const UART_BYTES_PER_S: f64 = 46_080.0;
/// Output the host has not read is dropped beyond this (a board's UART
/// does not wait for a host that is not there).
const MAX_QUEUE: usize = 64 * 1024;
const TICK: Duration = Duration::from_millis(1);

/// Line faults, settable while the device runs.
#[derive(Clone, Copy, Debug, Default)]
pub struct LineFaults {
    /// Probability that an output byte is lost.
    pub drop_prob: f64,
    /// Probability that an output byte has one bit flipped.
    pub flip_prob: f64,
    /// The device stops: no output, no answers (time goes on inside).
    pub stalled: bool,
}

/// What the line faults did so far (bytes sent, dropped, flipped).
#[derive(Debug, Default)]
pub struct FaultCounters {
    pub dropped: AtomicU64,
    pub flipped: AtomicU64,
    pub sent: AtomicU64,
}

enum Ctl {
    Unplug,
    Replug,
    Reboot,
}

struct Shared {
    faults: Mutex<LineFaults>,
    ctl: Mutex<VecDeque<Ctl>>,
    stop: AtomicBool,
    counters: FaultCounters,
    /// Current slave path (changes on replug).
    slave: Mutex<Option<PathBuf>>,
    /// Every byte the host was sent, faults included, while capturing.
    capture: Mutex<Option<Vec<u8>>>,
}

/// A running virtual device.
pub struct VirtualDevice {
    pub name: String,
    /// Stable path for the host to open.
    pub link: PathBuf,
    shared: Arc<Shared>,
    thread: Option<JoinHandle<()>>,
}

impl VirtualDevice {
    pub fn set_faults(&self, f: LineFaults) {
        *self.shared.faults.lock().unwrap() = f;
    }

    pub fn counters(&self) -> &FaultCounters {
        &self.shared.counters
    }

    /// The pty slave behind the link right now (`None` while unplugged).
    pub fn slave_path(&self) -> Option<PathBuf> {
        self.shared.slave.lock().unwrap().clone()
    }

    pub fn unplug(&self) {
        self.shared.ctl.lock().unwrap().push_back(Ctl::Unplug);
    }

    pub fn replug(&self) {
        self.shared.ctl.lock().unwrap().push_back(Ctl::Replug);
    }

    /// Power-cycles the board: the firmware boots again (new state, same body).
    pub fn reboot(&self) {
        self.shared.ctl.lock().unwrap().push_back(Ctl::Reboot);
    }

    /// Starts keeping a copy of every byte written to the host (what went
    /// over the line, after the faults): the ground truth of what arrived.
    pub fn start_capture(&self) {
        *self.shared.capture.lock().unwrap() = Some(Vec::new());
    }

    /// The bytes captured since `start_capture` (and stops capturing).
    pub fn take_capture(&self) -> Vec<u8> {
        self.shared.capture.lock().unwrap().take().unwrap_or_default()
    }
}

impl Drop for VirtualDevice {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::Release);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        let _ = std::fs::remove_file(&self.link);
    }
}

/// A board the device thread can drive, whichever kind.
trait Board {
    fn receive(&mut self, bytes: &[u8], out: &mut Vec<u8>);
    fn advance(&mut self, us: u64, out: &mut Vec<u8>);
}

impl Board for VirtualImuBoard {
    fn receive(&mut self, bytes: &[u8], out: &mut Vec<u8>) {
        VirtualImuBoard::receive(self, bytes, out)
    }
    fn advance(&mut self, us: u64, out: &mut Vec<u8>) {
        VirtualImuBoard::advance(self, us, out)
    }
}

struct Encoder {
    board: VirtualEncoderBoard,
    arm: Arc<Arm>,
    looping: bool,
    /// Rig time at the bridge's boot.
    t0: f64,
}

impl Board for Encoder {
    fn receive(&mut self, bytes: &[u8], out: &mut Vec<u8>) {
        self.board.receive(bytes, out)
    }
    fn advance(&mut self, us: u64, out: &mut Vec<u8>) {
        let (arm, looping, t0) = (self.arm.clone(), self.looping, self.t0);
        self.board.advance(
            us,
            move |t| {
                let t = t + t0;
                arm.flexion(if looping { t.rem_euclid(arm.duration_s) } else { t }).0
            },
            out,
        )
    }
}

/// A pty pair: we hold the master (the board's end) and the slave open,
/// so the line settings stay raw and the host may open and close the
/// slave as often as it likes.
struct Pty {
    master: OwnedFd,
    _slave: OwnedFd,
    path: PathBuf,
}

fn open_pty() -> std::io::Result<Pty> {
    let (mut m, mut s) = (0, 0);
    // SAFETY: openpty writes two descriptors; the name, termios and
    // winsize arguments may be null.
    let rc = unsafe { libc::openpty(&mut m, &mut s, std::ptr::null_mut(), std::ptr::null(), std::ptr::null()) };
    if rc != 0 {
        return Err(std::io::Error::last_os_error());
    }
    // SAFETY: both descriptors were just returned to us and are owned here.
    let (master, slave) = unsafe { (OwnedFd::from_raw_fd(m), OwnedFd::from_raw_fd(s)) };
    // SAFETY: plain fcntl/termios calls on descriptors we own.
    unsafe {
        let fl = libc::fcntl(m, libc::F_GETFL);
        libc::fcntl(m, libc::F_SETFL, fl | libc::O_NONBLOCK);
        // Raw: no echo, no line editing, no CR/LF translation, before any
        // host opens the slave.
        let mut t: libc::termios = std::mem::zeroed();
        libc::tcgetattr(s, &mut t);
        libc::cfmakeraw(&mut t);
        libc::tcsetattr(s, libc::TCSANOW, &t);
    }
    let mut buf = [0 as libc::c_char; 128];
    // SAFETY: the buffer is large enough for any pts name and NUL.
    let rc = unsafe { libc::ptsname_r(master.as_raw_fd(), buf.as_mut_ptr(), buf.len()) };
    if rc != 0 {
        return Err(std::io::Error::from_raw_os_error(rc));
    }
    // SAFETY: ptsname_r wrote a NUL-terminated string into buf.
    let name = unsafe { CStr::from_ptr(buf.as_ptr()) }.to_string_lossy().into_owned();
    Ok(Pty { master, _slave: slave, path: PathBuf::from(name) })
}

fn relink(link: &Path, target: &Path) -> std::io::Result<()> {
    let tmp = link.with_extension("new");
    let _ = std::fs::remove_file(&tmp);
    std::os::unix::fs::symlink(target, &tmp)?;
    std::fs::rename(&tmp, link)
}

/// Non-blocking read from the master; `Ok(0)` when nothing is there.
fn read_master(fd: &OwnedFd, buf: &mut [u8]) -> std::io::Result<usize> {
    // SAFETY: reading into a valid buffer from a descriptor we own.
    let n = unsafe { libc::read(fd.as_raw_fd(), buf.as_mut_ptr().cast(), buf.len()) };
    if n >= 0 {
        return Ok(n as usize);
    }
    let e = std::io::Error::last_os_error();
    match e.raw_os_error() {
        // EIO: no host has the slave open right now; not an error for us.
        Some(libc::EAGAIN) | Some(libc::EIO) => Ok(0),
        _ => Err(e),
    }
}

fn write_master(fd: &OwnedFd, buf: &[u8]) -> usize {
    // SAFETY: writing from a valid buffer to a descriptor we own.
    let n = unsafe { libc::write(fd.as_raw_fd(), buf.as_ptr().cast(), buf.len()) };
    n.max(0) as usize
}

fn spawn(
    name: &str,
    dir: &Path,
    mut make: Box<dyn FnMut() -> Box<dyn Board> + Send>,
) -> std::io::Result<VirtualDevice> {
    let link = dir.join(name);
    let pty = open_pty()?;
    relink(&link, &pty.path)?;
    let shared = Arc::new(Shared {
        faults: Mutex::new(LineFaults::default()),
        ctl: Mutex::new(VecDeque::new()),
        stop: AtomicBool::new(false),
        counters: FaultCounters::default(),
        capture: Mutex::new(None),
        slave: Mutex::new(Some(pty.path.clone())),
    });
    let sh = shared.clone();
    let link2 = link.clone();
    let seed = name.bytes().fold(0u64, |a, b| a.wrapping_mul(31).wrapping_add(u64::from(b)));
    let thread = std::thread::Builder::new().name(format!("sim-{name}")).spawn(move || {
        let mut board = make();
        let mut pty = Some(pty);
        let mut queue: VecDeque<u8> = VecDeque::new();
        let mut rng = Rng::new(seed);
        let mut last = Instant::now();
        let mut budget = 0.0f64;
        let mut carry_ns = 0u128;
        let mut inbuf = [0u8; 512];
        let mut out = Vec::new();
        while !sh.stop.load(Ordering::Acquire) {
            while let Some(c) = sh.ctl.lock().unwrap().pop_front() {
                match c {
                    Ctl::Unplug => {
                        pty = None;
                        queue.clear();
                        *sh.slave.lock().unwrap() = None;
                        let _ = std::fs::remove_file(&link2);
                    }
                    Ctl::Replug => {
                        if pty.is_none() {
                            if let Ok(p) = open_pty() {
                                let _ = relink(&link2, &p.path);
                                *sh.slave.lock().unwrap() = Some(p.path.clone());
                                pty = Some(p);
                            }
                            // A replugged board powers up afresh, its time
                            // starting now (not at the last loop's start).
                            board = make();
                            last = Instant::now();
                        }
                    }
                    Ctl::Reboot => {
                        queue.clear();
                        board = make();
                        last = Instant::now();
                    }
                }
            }
            let now = Instant::now();
            let elapsed = now - last;
            last = now;
            let faults = *sh.faults.lock().unwrap();
            // Time passes for the board whether or not anyone listens; an
            // unplugged board is off, a stalled one is hung.
            if let (Some(p), false) = (&pty, faults.stalled) {
                loop {
                    match read_master(&p.master, &mut inbuf) {
                        Ok(0) | Err(_) => break,
                        Ok(n) => board.receive(&inbuf[..n], &mut out),
                    }
                }
                // Whole microseconds, the remainder carried: truncating each
                // ~1.1 ms step lost ≈ 450 ppm, a clock error no board has. A
                // thread descheduled for a while catches up (up to a second,
                // as a board's FIFO would hold), so device time keeps real time.
                let ns = carry_ns + elapsed.as_nanos();
                carry_ns = ns % 1000;
                board.advance(((ns / 1000) as u64).min(1_000_000), &mut out);
                for &b in &out {
                    if faults.drop_prob > 0.0 && rng.uniform() < faults.drop_prob {
                        sh.counters.dropped.fetch_add(1, Ordering::Relaxed);
                        continue;
                    }
                    let mut b = b;
                    if faults.flip_prob > 0.0 && rng.uniform() < faults.flip_prob {
                        b ^= 1 << (rng.next_u64() % 8);
                        sh.counters.flipped.fetch_add(1, Ordering::Relaxed);
                    }
                    queue.push_back(b);
                }
                out.clear();
                while queue.len() > MAX_QUEUE {
                    queue.pop_front();
                }
                budget = (budget + elapsed.as_secs_f64() * UART_BYTES_PER_S).min(4096.0);
                let n = (budget as usize).min(queue.len());
                if n > 0 {
                    let (a, b) = queue.as_slices();
                    let chunk: Vec<u8> = a.iter().chain(b.iter()).take(n).copied().collect();
                    let w = write_master(&p.master, &chunk);
                    if let Some(c) = sh.capture.lock().unwrap().as_mut() {
                        c.extend_from_slice(&chunk[..w]);
                    }
                    queue.drain(..w);
                    budget -= w as f64;
                    sh.counters.sent.fetch_add(w as u64, Ordering::Relaxed);
                }
            }
            std::thread::sleep(TICK);
        }
    })?;
    Ok(VirtualDevice { name: name.to_string(), link, shared, thread: Some(thread) })
}

/// The three virtual devices of a demonstration or a test.
pub struct VirtualRig {
    pub dir: PathBuf,
    pub upper: VirtualDevice,
    pub forearm: VirtualDevice,
    pub encoder: VirtualDevice,
    truth: RigTruth,
}

/// Clock errors of a rig's devices, parts per million of what the host
/// reads off them (positive: the device's clock runs fast). `None` keeps
/// the subject's drawn values (a few tens of ppm after FREQ_FINE).
#[derive(Clone, Copy, Debug, Default)]
pub struct RigClocks {
    pub upper_ppm: Option<f64>,
    pub forearm_ppm: Option<f64>,
    pub encoder_ppm: Option<f64>,
}

/// What really happened, for tests that check the host's time base: the
/// arm the devices measure, on the rig's timeline (true seconds since the
/// rig started; every device, rebooted or not, samples the arm there).
#[derive(Clone)]
pub struct RigTruth {
    arm: Arc<Arm>,
    pub started: Instant,
}

impl RigTruth {
    fn looped(&self, t: f64) -> (f64, f64) {
        let shift = if t > 0.0 { t - t.rem_euclid(self.arm.duration_s) } else { 0.0 };
        (t, shift)
    }

    /// |ω| of a segment's board at rig time `t`, °/s (whatever the board's
    /// mounting, the norm is the same).
    pub fn gyro_norm_dps(&self, seg: Segment, t: f64) -> f64 {
        let (t, shift) = self.looped(t);
        self.arm.kinematics_on(seg, t, shift).0.norm().to_degrees()
    }

    /// The protocol's length: the subject repeats it on this period.
    pub fn loop_s(&self) -> f64 {
        self.arm.duration_s
    }

    /// Rig time now.
    pub fn now(&self) -> f64 {
        self.started.elapsed().as_secs_f64()
    }

    /// The encoder's shaft angle at rig time `t` (before zeroing), degrees.
    pub fn encoder_deg(&self, t: f64) -> f64 {
        self.arm.flexion(t.rem_euclid(self.arm.duration_s)).0
    }
}

impl VirtualRig {
    /// Starts the subject `seed` repeating the scenario on a loop, with the
    /// devices' links in `dir`.
    pub fn start(dir: &Path, seed: u64, scenario: super::arm::Scenario) -> std::io::Result<VirtualRig> {
        Self::start_with_clocks(dir, seed, scenario, RigClocks::default())
    }

    /// As [`start`](Self::start), with the devices' clocks off as given.
    pub fn start_with_clocks(
        dir: &Path,
        seed: u64,
        scenario: super::arm::Scenario,
        clocks: RigClocks,
    ) -> std::io::Result<VirtualRig> {
        std::fs::create_dir_all(dir)?;
        let subject = super::arm::Subject::generate(seed);
        let arm = Arc::new(Arm::new(scenario, subject));
        let root = Rng::new(seed);
        let started = Instant::now();
        let imu = |k: u64, seg: Segment, ppm: Option<f64>| -> Box<dyn FnMut() -> Box<dyn Board> + Send> {
            let arm = arm.clone();
            let mut errors = SensorErrors::generate(&mut root.fork(10 + k));
            errors.gyro_drift_dps_per_rt_s *= arm.scenario.gyro_drift_scale;
            if let Some(ppm) = ppm {
                errors.clock_residual_ppm = ppm;
            }
            let noise = root.fork(20 + k);
            Box::new(move || {
                // Board time starts at its (re)boot; the arm's timeline is
                // the real time since the rig started.
                let t0 = -started.elapsed().as_secs_f64();
                let mut model = ImuModel::new(arm.clone(), seg, errors.clone(), noise.clone(), t0);
                model.looping = true;
                let mut out = Vec::new();
                let id = super::imu_id(seed, k as u32);
                let mut b = VirtualImuBoard::new(model, errors.freq_fine, id, &mut out);
                b.sensor().set_clock_residual_ppm(errors.clock_residual_ppm);
                Box::new(BootThenRun { board: b, boot: out })
            })
        };
        let upper = spawn("upper", dir, imu(0, Segment::Upper, clocks.upper_ppm))?;
        let forearm = spawn("forearm", dir, imu(1, Segment::Forearm, clocks.forearm_ppm))?;
        let enc_arm = arm.clone();
        let ppm = clocks.encoder_ppm.unwrap_or_else(|| 40.0 * root.fork(30).normal());
        let encoder = spawn(
            "encoder",
            dir,
            Box::new(move || {
                let mut out = Vec::new();
                let mut board = VirtualEncoderBoard::new(super::encoder_id(seed), &mut out);
                board.clock_ppm = ppm;
                // The bridge's time starts at its (re)boot, the shaft turns
                // on the rig's timeline.
                let t0 = started.elapsed().as_secs_f64();
                Box::new(BootThenRun { board: Encoder { board, arm: enc_arm.clone(), looping: true, t0 }, boot: out })
            }),
        )?;
        Ok(VirtualRig { dir: dir.to_path_buf(), upper, forearm, encoder, truth: RigTruth { arm, started } })
    }

    pub fn truth(&self) -> RigTruth {
        self.truth.clone()
    }
}

/// Sends the boot announcement with the first output.
struct BootThenRun<B> {
    board: B,
    boot: Vec<u8>,
}

impl<B: Board> Board for BootThenRun<B> {
    fn receive(&mut self, bytes: &[u8], out: &mut Vec<u8>) {
        out.append(&mut self.boot);
        self.board.receive(bytes, out)
    }
    fn advance(&mut self, us: u64, out: &mut Vec<u8>) {
        out.append(&mut self.boot);
        self.board.advance(us, out)
    }
}
