//! `gonio joint`: the joint angle from two boards' CSVs, offline.

use std::path::PathBuf;

use gonio::pipeline::reference::ReferencePose;
use gonio_firmware::fusion::Algorithm;

use super::{parse_algorithm, write_stdout};

#[derive(clap::Args)]
pub struct Args {
    #[arg(long)]
    upper: PathBuf,
    #[arg(long)]
    forearm: PathBuf,
    #[arg(long, default_value = "gonio", value_parser = parse_algorithm)]
    algorithm: Algorithm,
    #[arg(long, default_value = "flexion")]
    method: String,
    /// The still reference pose at the start, seconds.
    #[arg(long = "rest-seconds", default_value_t = 8.0)]
    rest_seconds: f64,
    /// The angles as the live feed would have shown them, each from the
    /// data up to its time only. Without it, the recording is run twice
    /// and each value before the live angle was trusted is measured on
    /// the axes the whole recording converged on (see docs/accuracy.md,
    /// "Hindsight").
    #[arg(long)]
    live: bool,
}

pub fn run(Args { upper, forearm, algorithm, method, rest_seconds, live }: Args) -> Result<(), String> {
    use gonio::analysis::validation::How;
    let u = gonio::analysis::validation::read_imu_csv(&upper)?;
    let f = gonio::analysis::validation::read_imu_csv(&forearm)?;
    let how = How { hindsight: !live, ..How::default() };
    let run = gonio::analysis::validation::joint_angles_as(&u, &f, algorithm, &method, rest_seconds, how)?;
    if run.hindsight {
        eprintln!(
            "in hindsight: the values before the live angle was trusted are measured on the axes the whole \
             recording converged on (--live: as the live feed would have shown them)"
        );
    }
    match run.reference {
        ReferencePose::Start => {}
        ReferencePose::LaterStill { at_s } => {
            eprintln!("the arm moved in the first {rest_seconds} s: the reference pose is the first still moment, {at_s:.2} s in")
        }
        ReferencePose::Functional { at_s, turning_deg_s } => eprintln!(
            "the arm is never still: the reference pose is the moment it moved least, {at_s:.2} s in \
             ({turning_deg_s:.1} °/s); 0° is that pose, not a calibrated one"
        ),
    }
    // Euler angles: the method's three components (for `flexion`, ISB
    // flexion, carrying, pronation); trusted 0 marks values the method does
    // not stand by yet.
    let mut out = String::from("t,angle_deg,euler1_deg,euler2_deg,euler3_deg,uncertainty_deg,trusted\n");
    let mut b = ryu::Buffer::new();
    for j in &run.samples {
        for v in [j.t, j.angle_deg, j.euler_deg[0], j.euler_deg[1], j.euler_deg[2]] {
            out.push_str(b.format(v));
            out.push(',');
        }
        if let Some(u) = j.uncertainty_deg {
            out.push_str(b.format(u));
        }
        out.push(',');
        out.push_str(if j.trusted() { "1\n" } else { "0\n" });
    }
    write_stdout(out.as_bytes())
}
