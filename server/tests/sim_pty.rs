//! Virtual devices on pseudo-terminals, opened with tokio-serial like USB
//! serial ports: real-time streaming, open/close cycles, injected faults.

use std::time::Duration;

use gonio::sim::arm::Scenario;
use gonio::sim::pty::{LineFaults, VirtualRig};
use gonio_firmware::protocol::{frame_command, Command, FrameDecoder, LinkStats, Report, MAX_ENCODED};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio_serial::SerialStream;

fn open(path: &std::path::Path) -> SerialStream {
    let b = tokio_serial::new(path.to_string_lossy(), 460_800);
    SerialStream::open(&b).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

async fn send(port: &mut SerialStream, c: Command) {
    let mut buf = [0u8; MAX_ENCODED + 1];
    let n = frame_command(&c, &mut buf);
    port.write_all(&buf[..n]).await.unwrap();
}

/// Reads for `secs`, decoding; returns the reports and the link figures.
/// `None` from the read means the line ended (unplugged).
async fn listen(port: &mut SerialStream, secs: f64) -> (Vec<Report>, LinkStats, bool) {
    let mut dec = FrameDecoder::new();
    let mut reports = Vec::new();
    let mut buf = [0u8; 1024];
    let deadline = tokio::time::Instant::now() + Duration::from_secs_f64(secs);
    let mut ended = false;
    loop {
        match tokio::time::timeout_at(deadline, port.read(&mut buf)).await {
            Err(_) => break,
            Ok(Ok(0)) | Ok(Err(_)) => {
                ended = true;
                break;
            }
            Ok(Ok(n)) => {
                for &b in &buf[..n] {
                    if let Some(Ok(body)) = dec.push(b) {
                        if let Ok(r) = Report::decode(body.as_bytes()) {
                            reports.push(r);
                        }
                    }
                }
            }
        }
    }
    (reports, dec.stats, ended)
}

fn samples(r: &[Report]) -> Vec<gonio_firmware::protocol::Sample> {
    r.iter().filter_map(|r| if let Report::Sample(s) = r { Some(*s) } else { None }).collect()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn virtual_boards_stream_in_real_time_and_survive_faults() {
    let dir = tempfile::tempdir().unwrap();
    let rig = VirtualRig::start(dir.path(), 5, Scenario::default()).unwrap();

    // Real-time streaming at the configured rate.
    let mut port = open(&rig.forearm.link);
    send(&mut port, Command::SetConfig { seq: 1, odr: 4, accel_range: 0, gyro_range: 0, watermark: 2 }).await;
    send(&mut port, Command::Start { seq: 2 }).await;
    let (r, stats, _) = listen(&mut port, 3.0).await;
    let ff = r
        .iter()
        .find_map(|r| if let Report::Config(c) = r { Some(c.freq_fine) } else { None })
        .expect("Config after Start");
    let s = samples(&r);
    let expect = 104.0 * (1.0 + 0.0015 * f64::from(ff)) * 3.0;
    assert!((s.len() as f64 / expect - 1.0).abs() < 0.08, "{} samples in 3 s, expected ≈{expect}", s.len());
    assert!(s.windows(2).all(|w| w[1].seq == w[0].seq + 1), "no sample lost on a clean line");
    assert_eq!(stats.frame_errors(), 0);

    // Open/close cycles: the device keeps streaming, each opening works.
    drop(port);
    for _ in 0..3 {
        let mut p = open(&rig.forearm.link);
        let (r, _, _) = listen(&mut p, 0.3).await;
        assert!(!samples(&r).is_empty(), "still streaming after a reopen");
    }

    // Bit flips reach the decoder as CRC/COBS errors; nothing wrong decodes.
    let mut port = open(&rig.forearm.link);
    rig.forearm.set_faults(LineFaults { flip_prob: 0.002, ..LineFaults::default() });
    let flipped0 = rig.forearm.counters().flipped.load(std::sync::atomic::Ordering::Relaxed);
    let (r, stats, _) = listen(&mut port, 2.0).await;
    let flipped = rig.forearm.counters().flipped.load(std::sync::atomic::Ordering::Relaxed) - flipped0;
    assert!(flipped > 0);
    assert!(stats.frame_errors() > 0, "{flipped} flips, no frame error seen");
    assert!(stats.frame_errors() <= flipped);
    for w in samples(&r).windows(2) {
        // Surviving samples are in order: a corrupted frame was dropped,
        // never turned into a sample.
        assert!(w[1].seq > w[0].seq);
    }

    // Dropped bytes: gaps in the sample sequence, counted frame errors.
    rig.forearm.set_faults(LineFaults { drop_prob: 0.002, ..LineFaults::default() });
    let (r, stats, _) = listen(&mut port, 2.0).await;
    let s = samples(&r);
    assert!(s.windows(2).any(|w| w[1].seq > w[0].seq + 1), "a dropped byte costs its frame");
    assert!(stats.frame_errors() > 0);

    // A stalled device goes silent.
    rig.forearm.set_faults(LineFaults { stalled: true, ..LineFaults::default() });
    // What was on the line when it stalled still arrives, and on a loaded
    // machine late (a CI run once got 20 samples after a fixed 0.3 s
    // drain): drain until the line has been quiet for 0.2 s (at most 6 s; a
    // device that never stalls fails below).
    for _ in 0..30 {
        if listen(&mut port, 0.2).await.0.is_empty() {
            break;
        }
    }
    let (r, _, _) = listen(&mut port, 1.0).await;
    assert!(r.is_empty(), "stalled, yet sent {r:?}");
    rig.forearm.set_faults(LineFaults::default());

    // Unplug: the host's read ends; replug: a fresh board behind the same link.
    rig.forearm.unplug();
    let (_, _, ended) = listen(&mut port, 2.0).await;
    assert!(ended, "unplugging ends the host's reads");
    assert!(!rig.forearm.link.exists());
    rig.forearm.replug();
    tokio::time::sleep(Duration::from_millis(50)).await;
    let mut port = open(&rig.forearm.link);
    send(&mut port, Command::Identify { seq: 9 }).await;
    let (r, _, _) = listen(&mut port, 0.5).await;
    assert!(r.iter().any(|r| matches!(r, Report::Identity(i) if i.seq == 9)), "{r:?}");

    // A reboot: the firmware starts over and says so.
    rig.forearm.reboot();
    let (r, _, _) = listen(&mut port, 0.5).await;
    assert!(r.contains(&Report::Event { code: gonio_firmware::protocol::EventCode::Boot, detail: 1 }), "{r:?}");
    drop(rig);
}
