//! Device faults during a recording, with the line itself as the witness:
//! the virtual boards keep a copy of every byte they put on the line, faults
//! included, and decoding that copy gives exactly the samples that arrived
//! intact. Through bit flips, dropped bytes, a stalled board, an unplugged
//! one and a rebooting one, the session must go on and store each of those
//! samples: none lost, none invented from a damaged frame.

use std::time::Duration;

use gonio::records::store::chunk::ImuRecord;
use gonio::records::store::{Record, Stream};
use gonio::sim::arm::Scenario;
use gonio::sim::pty::{LineFaults, VirtualDevice, VirtualRig};
use gonio_firmware::protocol::{FrameDecoder, Report, Sample};
use serde_json::json;

mod common;
use common::{call, connect_rig, server, start_recording, wait_streaming};

/// What one sample is, for comparing the line with the database.
type Key = (u32, u32, u8, [i16; 3], [i16; 3]);

/// The samples in the bytes that went over the line, in order, and the
/// number of frames that did not decode.
fn on_the_line(bytes: &[u8]) -> (Vec<Key>, u64) {
    let mut dec = FrameDecoder::new();
    let mut out = Vec::new();
    for &b in bytes {
        if let Some(Ok(body)) = dec.push(b) {
            if let Ok(Report::Sample(Sample { seq, ticks, flags, gyro, accel, .. })) = Report::decode(body.as_bytes()) {
                out.push((seq, ticks, flags, gyro, accel));
            }
        }
    }
    (out, dec.stats.frame_errors())
}

fn stored(records: &[Record]) -> Vec<Key> {
    records
        .iter()
        .filter_map(|r| match r {
            Record::Imu(ImuRecord { seq, ticks, flags, gyro, accel, .. }) => {
                Some((*seq, *ticks, *flags, *gyro, *accel))
            }
            _ => None,
        })
        .collect()
}

async fn with_faults(d: &VirtualDevice, f: LineFaults, secs: f64) {
    d.set_faults(f);
    tokio::time::sleep(Duration::from_secs_f64(secs)).await;
    d.set_faults(LineFaults::default());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_intact_sample_is_stored_through_every_fault() {
    let tmp = tempfile::tempdir().unwrap();
    let rig = VirtualRig::start(&tmp.path().join("dev"), 21, Scenario::default()).unwrap();
    let s = server(&tmp.path().join("gonio.db")).await;
    connect_rig(&s, &rig).await;
    rig.upper.start_capture();
    rig.forearm.start_capture();
    let session = start_recording(&s, json!({})).await;
    tokio::time::sleep(Duration::from_secs(1)).await;

    // One fault after another, then two at once.
    with_faults(&rig.upper, LineFaults { flip_prob: 0.002, ..Default::default() }, 1.5).await;
    with_faults(&rig.forearm, LineFaults { drop_prob: 0.002, ..Default::default() }, 1.5).await;
    with_faults(&rig.upper, LineFaults { stalled: true, ..Default::default() }, 1.5).await;
    wait_streaming(&s, 3).await;
    rig.forearm.unplug();
    tokio::time::sleep(Duration::from_secs(1)).await;
    rig.forearm.replug();
    wait_streaming(&s, 3).await;
    rig.upper.reboot();
    tokio::time::sleep(Duration::from_millis(300)).await;
    wait_streaming(&s, 3).await;
    let both = LineFaults { flip_prob: 0.001, drop_prob: 0.001, ..Default::default() };
    rig.forearm.set_faults(both);
    with_faults(&rig.upper, both, 1.0).await;
    rig.forearm.set_faults(LineFaults::default());
    tokio::time::sleep(Duration::from_secs(1)).await;

    let (st, v) = call(&s, "POST", "/api/stations/1/acquisition/stop", None).await;
    let captures = [rig.upper.take_capture(), rig.forearm.take_capture()];
    assert_eq!((st.as_u16(), v["status"].as_str()), (200, Some("completed")), "the session survived: {v}");
    let x = s.store.session(session).await.unwrap();
    for fault in ["unplugged", "rebooted"] {
        assert!(x.faults.contains(fault), "the session's record names the fault `{fault}`: {}", x.faults);
    }

    let boards = [("upper", &rig.upper, Stream::Upper), ("forearm", &rig.forearm, Stream::Forearm)];
    for ((name, board, stream), capture) in boards.into_iter().zip(captures) {
        let (line, damaged) = on_the_line(&capture);
        let kept = stored(&s.store.read_stream(session, stream).await.unwrap());
        assert!(kept.len() > 500, "{name}: {} samples stored", kept.len());
        // The recording is a stretch of the line: from its first stored
        // sample to its last, every intact sample, in order, and nothing
        // else; after it, only what was still on its way at Stop.
        let first = line.iter().position(|k| *k == kept[0]).expect("the first stored sample was on the line");
        let last =
            line.iter().rposition(|k| k == kept.last().unwrap()).expect("the last stored sample was on the line");
        let window = &line[first..=last];
        let after_stop = line.len() - last - 1;
        assert!(
            after_stop < 52,
            "{name}: {after_stop} intact samples after the last stored one (half a second's worth at most)"
        );
        let lost: Vec<_> = window.iter().filter(|k| !kept.contains(k)).collect();
        let invented: Vec<_> = kept.iter().filter(|k| !line.contains(k)).collect();
        let c = board.counters();
        println!(
            "{name}: {} bytes flipped, {} dropped, {damaged} frames damaged; {} intact samples on the line during the \
             recording, {} stored, {} lost, {} invented ({after_stop} in flight at Stop)",
            c.flipped.load(std::sync::atomic::Ordering::Relaxed),
            c.dropped.load(std::sync::atomic::Ordering::Relaxed),
            window.len(),
            kept.len(),
            lost.len(),
            invented.len()
        );
        assert!(damaged > 0, "{name}: the faults damaged frames");
        assert!(
            invented.is_empty(),
            "{name}: stored samples that never arrived intact: {:?}",
            &invented[..3.min(invented.len())]
        );
        assert!(lost.is_empty(), "{name}: intact samples not stored: {:?}", &lost[..5.min(lost.len())]);
        assert_eq!(window, &kept[..], "{name}: stored in the order they arrived");
    }
    drop(rig);
}
