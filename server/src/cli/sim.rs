//! `gonio sim`: virtual devices (a simulated subject performing the
//! validation protocol, with the real firmware on emulated sensors), live
//! on pseudo-terminals or recorded into a folder.

use std::path::PathBuf;

use super::{runtime, shutdown_signal};

#[derive(clap::Args)]
pub struct SimArgs {
    /// Write a whole session into DIR (faster than real time, no ports):
    /// upper.csv, forearm.csv, encoder.csv, truth.csv, meta.json.
    #[arg(long, value_name = "DIR")]
    record: Option<PathBuf>,
    /// Live mode: folder for the devices' links (default: a new temp folder).
    #[arg(long, value_name = "DIR", conflicts_with = "record")]
    dir: Option<PathBuf>,
    /// Subject seed (the same seed gives the same subject and session).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Board placement: p1 (near shoulder and elbow) or p2 (muscle bellies).
    #[arg(long, default_value = "p1", value_parser = ["p1", "p2", "P1", "P2"])]
    placement: String,
    /// Mounting: protocol (±10°) or free (any rotation on the segment).
    #[arg(long, default_value = "protocol", value_parser = ["protocol", "free"])]
    mounting: String,
    /// Upper-arm elevation in degrees (thesis: 0, 45, 90).
    #[arg(long, default_value_t = 0.0)]
    inclination: f64,
    /// Plane of the elevation: sagittal or frontal.
    #[arg(long, default_value = "sagittal", value_parser = ["sagittal", "frontal"])]
    plane: String,
    /// Repetitions per velocity block.
    #[arg(long, default_value_t = 10)]
    reps: usize,
    /// Mean forearm angular speeds of the blocks, °/s, comma-separated.
    #[arg(long, value_delimiter = ',', default_values_t = [37.284, 42.746, 104.234])]
    velocities: Vec<f64>,
    /// Ablation: scale the soft-tissue motion under the boards (0 = none).
    #[arg(long = "soft-tissue", default_value_t = 1.0)]
    soft_tissue: f64,
    /// Ablation: scale the gyroscopes' bias random walk (0 = none).
    #[arg(long = "gyro-drift", default_value_t = 1.0)]
    gyro_drift: f64,
}

impl SimArgs {
    fn scenario(&self) -> gonio::sim::arm::Scenario {
        use gonio::sim::arm::*;
        Scenario {
            placement: if self.placement.eq_ignore_ascii_case("p2") { Placement::P2 } else { Placement::P1 },
            mounting: if self.mounting == "free" { Mounting::Free } else { Mounting::Protocol },
            inclination_deg: self.inclination,
            plane: if self.plane == "frontal" { Plane::Frontal } else { Plane::Sagittal },
            reps: self.reps,
            velocities_dps: self.velocities.clone(),
            soft_tissue_scale: self.soft_tissue,
            gyro_drift_scale: self.gyro_drift,
            ..Scenario::default()
        }
    }
}

/// `gonio sim` without --record: virtual devices on pseudo-terminals until
/// Ctrl-C.
fn live(args: &SimArgs) -> Result<(), String> {
    let dir =
        args.dir.clone().unwrap_or_else(|| std::env::temp_dir().join(format!("gonio-sim-{}", std::process::id())));
    let rig = gonio::sim::pty::VirtualRig::start(&dir, args.seed, args.scenario())
        .map_err(|e| format!("{}: {e}", dir.display()))?;
    println!("virtual devices (460800 8N1; open them like USB serial ports):");
    for d in [&rig.upper, &rig.forearm, &rig.encoder] {
        println!(
            "  {:<8} {}  ->  {}",
            d.name,
            d.link.display(),
            d.slave_path().map(|p| p.display().to_string()).unwrap_or_default()
        );
    }
    println!("the subject repeats the validation protocol on a loop; Ctrl-C stops");
    runtime()?.block_on(shutdown_signal());
    drop(rig);
    let _ = std::fs::remove_dir(&dir);
    Ok(())
}

pub fn run(args: SimArgs) -> Result<(), String> {
    let Some(dir) = &args.record else {
        return live(&args);
    };
    let rec = gonio::sim::record::record(args.seed, args.scenario(), Default::default())?;
    rec.write(dir)?;
    let m = &rec.meta;
    println!("recorded {} ({:.1} s) into {}", m.format, m.duration_s, dir.display());
    println!(
        "  upper {} samples at {:.3} Hz, forearm {} samples at {:.3} Hz, encoder {:.1} Hz",
        m.upper.samples, m.upper.rate_hz, m.forearm.samples, m.forearm.rate_hz, m.encoder_rate_hz
    );
    println!("  flexion {:.1}°..{:.1}°", m.flexion_range_deg[0], m.flexion_range_deg[1]);
    for b in &m.blocks {
        println!(
            "  block {:.1} °/s: mean forearm gyro norm {:.1} °/s ({:.1}–{:.1} s)",
            b.velocity_target_dps, b.forearm_gyro_norm_mean_dps, b.start_s, b.end_s
        );
    }
    Ok(())
}
