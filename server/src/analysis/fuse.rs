//! `gonio fuse`: orientation from a gyroscope + accelerometer CSV, with the
//! board's own filters.

use std::io::BufRead;

use gonio_firmware::fusion::{Algorithm, AnyFilter, OrientationFilter};

use crate::records::csv::{push_f32_fields, CsvError, NumericRows, IMU_COLUMNS};

pub const OUTPUT_HEADER: &str = "t,qw,qx,qy,qz\n";

/// `NAME=VALUE` settings over the algorithm's defaults.
pub fn parse_params(algorithm: Algorithm, settings: &[String]) -> Result<[f32; 4], String> {
    let names = algorithm.param_names();
    let mut params = algorithm.default_params();
    for s in settings {
        let (name, value) = s.split_once('=').ok_or_else(|| format!("--param `{s}`: expected NAME=VALUE"))?;
        let valid: Vec<&str> = names.iter().copied().filter(|n| !n.is_empty()).collect();
        let i = names
            .iter()
            .position(|n| !n.is_empty() && *n == name.trim())
            .ok_or_else(|| format!("--param `{name}`: {} takes {}", algorithm.name(), valid.join(", ")))?;
        let v: f32 = value.trim().parse().map_err(|_| format!("--param {name}: `{value}` is not a number"))?;
        if !v.is_finite() || v <= 0.0 {
            return Err(format!("--param {name}: must be a positive number, got {value}"));
        }
        params[i] = v;
    }
    Ok(params)
}

/// A board filter fed `t,gx,gy,gz,ax,ay,az` rows: the dt between rows,
/// time that never goes backwards. `gonio fuse` and `gonio joint` share it.
pub struct RowFilter {
    filter: AnyFilter,
    prev_t: Option<f64>,
}

impl RowFilter {
    pub fn new(algorithm: Algorithm, params: [f32; 4]) -> Self {
        RowFilter { filter: AnyFilter::new(algorithm, params), prev_t: None }
    }

    /// The orientation after this row, or why the row's time is invalid.
    pub fn step(&mut self, row: &[f64; 7]) -> Result<gonio_firmware::math::Quat, String> {
        let [t, gx, gy, gz, ax, ay, az] = *row;
        let dt = match self.prev_t {
            Some(p) if t < p => return Err(format!("time goes backwards ({t} after {p})")),
            Some(p) => (t - p) as f32,
            // The first row initialises the inclination; its dt is unused.
            None => 0.01,
        };
        self.prev_t = Some(t);
        self.filter.update([gx as f32, gy as f32, gz as f32], [ax as f32, ay as f32, az as f32], dt);
        Ok(self.filter.quaternion())
    }
}

/// Runs the filter over every row and returns the whole output CSV, so a
/// malformed row leaves nothing half-written.
pub fn fuse(input: impl BufRead, algorithm: Algorithm, params: [f32; 4]) -> Result<Vec<u8>, CsvError> {
    let mut rows = NumericRows::new(input, IMU_COLUMNS)?;
    let mut filter = RowFilter::new(algorithm, params);
    let mut out = Vec::with_capacity(1 << 20);
    out.extend_from_slice(OUTPUT_HEADER.as_bytes());
    while let Some(row) = rows.next_row() {
        let row = row?;
        let q = filter.step(&row).map_err(|reason| CsvError { line: rows.line(), reason })?;
        // t as the input wrote it: the rows join on it exactly.
        out.extend_from_slice(rows.first_field());
        push_f32_fields(&mut out, &[q.w, q.x, q.y, q.z]);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn params_by_name() {
        assert_eq!(parse_params(Algorithm::Madgwick, &["beta=0.05".into()]).unwrap()[0], 0.05);
        let e = parse_params(Algorithm::Madgwick, &["gain=1".into()]).unwrap_err();
        assert!(e.contains("beta"), "{e}");
        assert!(parse_params(Algorithm::Ekf, &["gyro_noise=-1".into()]).is_err());
    }

    #[test]
    fn one_output_row_per_input_row_and_strict_errors() {
        let input = "t,gx,gy,gz,ax,ay,az\n0,0,0,0,0,0,9.81\n0.01,0,0,0.1,0,0,9.81\n0.02,0,0,0.1,0,0,9.81\n";
        let out =
            String::from_utf8(fuse(input.as_bytes(), Algorithm::Madgwick, [0.1, 0.0, 0.0, 0.0]).unwrap()).unwrap();
        let lines: Vec<&str> = out.lines().collect();
        assert_eq!(lines[0], "t,qw,qx,qy,qz");
        assert_eq!(lines.len(), 4);
        assert!(lines[1].starts_with("0,1.0,"), "{}", lines[1]);
        let bad = "t,gx,gy,gz,ax,ay,az\n0,0,0,0,0,0,9.81\n0.01,0,0,x,0,0,9.81\n";
        let e = fuse(bad.as_bytes(), Algorithm::Ekf, Algorithm::Ekf.default_params()).unwrap_err();
        assert_eq!(e.line, 3);
        let back = "t,gx,gy,gz,ax,ay,az\n1,0,0,0,0,0,9.81\n0.5,0,0,0,0,0,9.81\n";
        assert_eq!(fuse(back.as_bytes(), Algorithm::Ekf, [0.0; 4]).unwrap_err().line, 3);
    }
}
