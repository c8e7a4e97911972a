//! How far a stored stream's host times are from what really happened: the
//! stream's values against the simulated truth ([`super::pty::RigTruth`]),
//! the truth shifted until the two correlate best. For tests and benchmarks
//! of the time base; the product never knows the truth.

use super::arm::Segment;
use super::pty::RigTruth;
use crate::records::store::Record;

/// One stream's lag: stored host time minus true time, seconds (positive:
/// the stream is stamped late), and the correlation at that lag.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Lag {
    pub lag_s: f64,
    pub correlation: f64,
    pub samples: usize,
}

/// Which truth a stream is compared with.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TruthStream {
    Upper,
    Forearm,
    Encoder,
}

impl TruthStream {
    pub const ALL: [TruthStream; 3] = [TruthStream::Upper, TruthStream::Forearm, TruthStream::Encoder];

    pub fn name(self) -> &'static str {
        self.stored().name()
    }

    /// The recorded stream it is the truth of.
    pub fn stored(self) -> crate::records::store::Stream {
        use crate::records::store::Stream;
        match self {
            TruthStream::Upper => Stream::Upper,
            TruthStream::Forearm => Stream::Forearm,
            TruthStream::Encoder => Stream::Encoder,
        }
    }
}

/// `(t, value)` of a stored stream, in the units the truth has up to a
/// scale (gyroscope norm in counts, encoder position in degrees).
pub fn stream_values(records: &[Record]) -> Vec<(f64, f64)> {
    records
        .iter()
        .filter_map(|r| match r {
            Record::Imu(x) => {
                let g = x.gyro.map(f64::from);
                Some((x.t, (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt()))
            }
            Record::Encoder(e) => Some((e.t, gonio_firmware::encoder::position_degrees(e.position))),
            Record::Joint(_) => None,
        })
        .collect()
}

/// The lag of `values` (host times) against the truth, with `rig_start`
/// the host time at which the rig's timeline began. Searched over ±`max_s`
/// in 1 ms steps, then refined to 0.05 ms. `None` with too little
/// movement to tell (correlation below 0.9 everywhere).
pub fn lag(truth: &RigTruth, stream: TruthStream, values: &[(f64, f64)], rig_start: f64, max_s: f64) -> Option<Lag> {
    let (first, last) = (values.first()?.0, values.last()?.0);
    // The truth on a 0.5 ms grid over the stream's span, searched margin included.
    let step = 5e-4;
    let t0 = first - rig_start - max_s - 0.01;
    let n = ((last - first + 2.0 * max_s + 0.02) / step) as usize + 2;
    let grid: Vec<f64> = (0..n)
        .map(|k| {
            let t = t0 + k as f64 * step;
            match stream {
                TruthStream::Upper => truth.gyro_norm_dps(Segment::Upper, t),
                TruthStream::Forearm => truth.gyro_norm_dps(Segment::Forearm, t),
                TruthStream::Encoder => truth.encoder_deg(t),
            }
        })
        .collect();
    let at = |t: f64| {
        let x = (t - t0) / step;
        let k = (x.floor() as usize).min(n - 2);
        let f = x - k as f64;
        grid[k] * (1.0 - f) + grid[k + 1] * f
    };
    let corr = |l: f64| {
        let (mut sa, mut sb, mut saa, mut sbb, mut sab) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for &(t, v) in values {
            let w = at(t - rig_start - l);
            sa += v;
            sb += w;
            saa += v * v;
            sbb += w * w;
            sab += v * w;
        }
        let m = values.len() as f64;
        let cov = sab - sa * sb / m;
        let (va, vb) = (saa - sa * sa / m, sbb - sb * sb / m);
        if va > 0.0 && vb > 0.0 {
            cov / (va * vb).sqrt()
        } else {
            0.0
        }
    };
    let coarse = (-(max_s / 1e-3) as i64..=(max_s / 1e-3) as i64).map(|k| k as f64 * 1e-3);
    let (mut best_l, mut best_c) = (0.0, f64::MIN);
    for l in coarse {
        let c = corr(l);
        if c > best_c {
            (best_l, best_c) = (l, c);
        }
    }
    let centre = best_l;
    for k in -20..=20 {
        let l = centre + f64::from(k) * 5e-5;
        let c = corr(l);
        if c > best_c {
            (best_l, best_c) = (l, c);
        }
    }
    (best_c >= 0.9).then_some(Lag { lag_s: best_l, correlation: best_c, samples: values.len() })
}
