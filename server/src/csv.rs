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
    buf: String,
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
        Ok(NumericRows { input, line: 1, buf: String::new() })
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
        match self.input.read_line(&mut self.buf) {
            Ok(0) => None,
            Ok(_) => Some(parse_row(self.buf.trim_end_matches(['\n', '\r']), self.line)),
            Err(e) => Some(Err(CsvError { line: self.line, reason: e.to_string() })),
        }
    }
}

fn parse_row<const N: usize>(row: &str, line: usize) -> Result<[f64; N], CsvError> {
    let mut out = [0.0; N];
    let mut fields = row.split(',');
    for (i, slot) in out.iter_mut().enumerate() {
        let field = fields
            .next()
            .ok_or_else(|| CsvError { line, reason: format!("expected at least {N} columns, found {i}") })?;
        let v: f64 = field
            .trim()
            .parse()
            .map_err(|_| CsvError { line, reason: format!("column {} is not a number: `{}`", i + 1, field.trim()) })?;
        if !v.is_finite() {
            return Err(CsvError { line, reason: format!("column {} is not finite: `{}`", i + 1, field.trim()) });
        }
        *slot = v;
    }
    Ok(out)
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
