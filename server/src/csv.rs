//! Reading the numeric CSV layouts of the offline tools (`t,gx,gy,gz,ax,ay,az`
//! and friends). Strict: a wrong header or a malformed row is an error with
//! its line number (the header is line 1) and the reason, never a skipped row.

use std::fmt;
use std::io::BufRead;

#[derive(Debug, PartialEq)]
pub struct CsvError {
    /// 1-based line in the file; 0 when the file itself is the problem.
    pub line: usize,
    pub reason: String,
}

impl fmt::Display for CsvError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.line == 0 {
            write!(f, "{}", self.reason)
        } else {
            write!(f, "line {}: {}", self.line, self.reason)
        }
    }
}

impl std::error::Error for CsvError {}

/// Rows of `N` leading numeric columns; columns after them are ignored.
pub struct NumericRows<R, const N: usize> {
    input: R,
    line: usize,
    buf: Vec<u8>,
}

impl<R: BufRead, const N: usize> NumericRows<R, N> {
    /// Checks that the header starts with `columns` (extra columns may follow).
    pub fn new(mut input: R, columns: [&str; N]) -> Result<Self, CsvError> {
        let mut header = String::new();
        let n = input.read_line(&mut header).map_err(|e| CsvError { line: 1, reason: e.to_string() })?;
        if n == 0 {
            return Err(CsvError {
                line: 0,
                reason: format!("empty input: expected a header `{}`", columns.join(",")),
            });
        }
        let got: Vec<&str> = header.trim_end_matches(['\n', '\r']).split(',').map(str::trim).collect();
        if got.len() < N || got[..N] != columns {
            return Err(CsvError {
                line: 1,
                reason: format!("header must start with `{}`, found `{}`", columns.join(","), header.trim_end()),
            });
        }
        Ok(NumericRows { input, line: 1, buf: Vec::with_capacity(256) })
    }

    /// Line number of the row returned last.
    pub fn line(&self) -> usize {
        self.line
    }

    /// The next row, `None` at the end. Blank lines are errors too: a
    /// recording has no holes.
    pub fn next_row(&mut self) -> Option<Result<[f64; N], CsvError>> {
        self.buf.clear();
        self.line += 1;
        match self.input.read_until(b'\n', &mut self.buf) {
            Ok(0) => None,
            Ok(_) => {
                let mut row = &self.buf[..];
                while let [rest @ .., b'\n' | b'\r'] = row {
                    row = rest;
                }
                Some(parse_row(row, self.line))
            }
            Err(e) => Some(Err(CsvError { line: self.line, reason: e.to_string() })),
        }
    }
}

fn parse_row<const N: usize>(row: &[u8], line: usize) -> Result<[f64; N], CsvError> {
    let mut out = [0.0; N];
    let mut fields = row.split(|&b| b == b',');
    for (i, slot) in out.iter_mut().enumerate() {
        let field = fields
            .next()
            .ok_or_else(|| CsvError { line, reason: format!("expected at least {N} columns, found {i}") })?;
        let field = field.trim_ascii();
        let shown = || String::from_utf8_lossy(field).into_owned();
        let v = parse_f64(field)
            .ok_or_else(|| CsvError { line, reason: format!("column {} is not a number: `{}`", i + 1, shown()) })?;
        if !v.is_finite() {
            return Err(CsvError { line, reason: format!("column {} is not finite: `{}`", i + 1, shown()) });
        }
        *slot = v;
    }
    Ok(out)
}

/// Powers of ten exactly representable in f64.
const POW10: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16, 1e17, 1e18, 1e19, 1e20,
    1e21, 1e22,
];

/// Decimal text to f64, correctly rounded. Sensor CSVs hold short plain
/// decimals (`-0.0123`, `9.81`, `1.5e-3`): when the digits fit in 2⁵³ and
/// the power of ten is exact, one IEEE multiplication or division of two
/// exact values is the correctly rounded result (Clinger's fast path), at
/// a fraction of the general algorithm's cost. Everything else goes to
/// `str::parse`, so the result is always the one `str::parse` gives.
pub fn parse_f64(b: &[u8]) -> Option<f64> {
    let (neg, mut i) = match b.first() {
        Some(b'-') => (true, 1),
        Some(b'+') => (false, 1),
        _ => (false, 0),
    };
    let mut mantissa: u64 = 0;
    let mut digits = 0u32;
    let mut exp10: i32 = 0;
    let start = i;
    while i < b.len() && b[i].is_ascii_digit() {
        mantissa = mantissa.wrapping_mul(10).wrapping_add(u64::from(b[i] - b'0'));
        digits += 1;
        i += 1;
    }
    if i < b.len() && b[i] == b'.' {
        i += 1;
        while i < b.len() && b[i].is_ascii_digit() {
            mantissa = mantissa.wrapping_mul(10).wrapping_add(u64::from(b[i] - b'0'));
            digits += 1;
            exp10 -= 1;
            i += 1;
        }
    }
    if i < b.len() && (b[i] == b'e' || b[i] == b'E') {
        i += 1;
        let (eneg, mut j) = match b.get(i) {
            Some(b'-') => (true, i + 1),
            Some(b'+') => (false, i + 1),
            _ => (false, i),
        };
        let mut e: i32 = 0;
        let estart = j;
        while j < b.len() && b[j].is_ascii_digit() && e < 10_000 {
            e = e * 10 + i32::from(b[j] - b'0');
            j += 1;
        }
        if j == estart {
            return None;
        }
        exp10 += if eneg { -e } else { e };
        i = j;
    }
    let fast = i == b.len() && digits > 0 && digits <= 19 && i > start && mantissa < (1u64 << 53) && exp10.abs() <= 22;
    if !fast {
        return std::str::from_utf8(b).ok()?.parse().ok();
    }
    let m = mantissa as f64;
    let v = if exp10 < 0 { m / POW10[(-exp10) as usize] } else { m * POW10[exp10 as usize] };
    Some(if neg { -v } else { v })
}

/// Appends `v` in shortest round-trip form.
pub fn push_f64(out: &mut Vec<u8>, v: f64, buf: &mut ryu::Buffer) {
    out.extend_from_slice(buf.format(v).as_bytes());
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_and_rows() {
        let data = "t,a,b,extra\n0,1,2,x\n0.5,3e-1,-4,\n";
        let mut r = NumericRows::<_, 3>::new(data.as_bytes(), ["t", "a", "b"]).unwrap();
        assert_eq!(r.next_row().unwrap().unwrap(), [0.0, 1.0, 2.0]);
        assert_eq!(r.next_row().unwrap().unwrap(), [0.5, 0.3, -4.0]);
        assert!(r.next_row().is_none());
    }

    #[test]
    fn fast_parse_agrees_with_std_everywhere() {
        let cases = [
            "0",
            "-0",
            "1",
            "-1.5",
            "9.80665",
            "0.0035",
            "-0.018292871",
            "1e-3",
            "1.5E+2",
            "+3.25",
            "123456789012345678",
            "0.1",
            "0.30000000000000004",
            "1.7976931348623157e308",
            "5e-324",
            "1e23",
            "12345678901234567890",
            ".5",
            "5.",
            "1e",
            "abc",
            "",
            "-",
            "1.2.3",
            "1e5x",
            "inf",
            "NaN",
        ];
        for c in cases {
            assert_eq!(parse_f64(c.as_bytes()).map(f64::to_bits), c.parse::<f64>().ok().map(f64::to_bits), "`{c}`");
        }
        // A sweep of typical sensor values.
        let mut x = 1.0e-6f64;
        while x < 1e6 {
            for s in [format!("{x}"), format!("{:.6}", x), format!("-{:.9}", x), format!("{x:e}")] {
                assert_eq!(parse_f64(s.as_bytes()).map(f64::to_bits), s.parse::<f64>().ok().map(f64::to_bits), "`{s}`");
            }
            x *= 1.37;
        }
    }

    #[test]
    fn errors_name_the_line() {
        let bad_header = NumericRows::<_, 2>::new("t,x\n".as_bytes(), ["t", "y"]).err().unwrap();
        assert_eq!(bad_header.line, 1);
        let mut r = NumericRows::<_, 2>::new("t,y\n1,2\n3\n4,nan\n5,abc\n".as_bytes(), ["t", "y"]).unwrap();
        assert!(r.next_row().unwrap().is_ok());
        assert_eq!(r.next_row().unwrap().unwrap_err().to_string(), "line 3: expected at least 2 columns, found 1");
        assert_eq!(r.next_row().unwrap().unwrap_err().line, 4);
        assert_eq!(r.next_row().unwrap().unwrap_err().to_string(), "line 5: column 2 is not a number: `abc`");
    }
}
