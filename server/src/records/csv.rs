//! Reading the numeric CSV layouts of the offline tools (`t,gx,gy,gz,ax,ay,az`
//! and friends). Strict: a wrong header or a malformed row is an error with
//! its line number (the header is line 1) and the reason, never a skipped row.

use std::fmt;
use std::io::BufRead;

/// A board's raw data as the offline tools read it: time (s), gyroscope
/// (rad/s), accelerometer (g).
pub const IMU_COLUMNS: [&str; 7] = ["t", "gx", "gy", "gz", "ax", "ay", "az"];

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
    /// The last row's first field as written (for tools that echo it).
    first: Vec<u8>,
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
        Ok(NumericRows { input, line: 1, buf: Vec::with_capacity(256), first: Vec::with_capacity(32) })
    }

    /// Line number of the row returned last.
    pub fn line(&self) -> usize {
        self.line
    }

    /// The first field of the row returned last, as written (trimmed).
    pub fn first_field(&self) -> &[u8] {
        &self.first
    }

    /// The next row, `None` at the end. Blank lines are errors too: a
    /// recording has no holes.
    pub fn next_row(&mut self) -> Option<Result<[f64; N], CsvError>> {
        self.line += 1;
        // Fast path: a row of plain decimals wholly in the reader's buffer
        // is parsed where it lies, in one pass. Anything else (a row across
        // two buffer fills, spaces, exponents, an error) takes the strict
        // path below, which gives the same values, or the error.
        if let Ok(buf) = self.input.fill_buf() {
            if let Some((row, first_end, used)) = fast::row::<N>(buf) {
                self.first.clear();
                self.first.extend_from_slice(&buf[..first_end]);
                self.input.consume(used);
                return Some(Ok(row));
            }
        }
        self.buf.clear();
        match self.input.read_until(b'\n', &mut self.buf) {
            Ok(0) => None,
            Ok(_) => {
                let mut row = &self.buf[..];
                while let [rest @ .., b'\n' | b'\r'] = row {
                    row = rest;
                }
                let parsed = parse_row(row, self.line);
                self.first.clear();
                if let Some(first) = row.split(|&b| b == b',').next() {
                    self.first.extend_from_slice(first.trim_ascii());
                }
                Some(parsed)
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

/// Appends `,x` for each value, then the newline: the end of an output row,
/// in one copy. Each x in decimal with 9 significant digits, trailing zeros
/// trimmed: always enough to read back the same f32 (the decimal is within
/// 0.5·10⁻⁸ of x relative, and f32 values are 6·10⁻⁸ apart relative), and a
/// few integer operations instead of a shortest-form search. Values outside
/// [10⁻¹⁰, 10) (never a unit quaternion's components) go to `ryu`.
pub fn push_f32_fields(out: &mut Vec<u8>, values: &[f32]) {
    let mut line = [0u8; 256];
    let mut n = 0;
    for &x in values {
        if n + 26 > line.len() {
            out.extend_from_slice(&line[..n]);
            n = 0;
        }
        line[n] = b',';
        n += 1;
        n += write_f32(x, (&mut line[n..n + 24]).try_into().unwrap());
    }
    line[n] = b'\n';
    out.extend_from_slice(&line[..n + 1]);
}

/// One value of [`push_f32_fields`]; returns the length written.
fn write_f32(x: f32, text: &mut [u8; 24]) -> usize {
    let a = f64::from(x).abs();
    if !(1e-10..10.0).contains(&a) {
        let mut ryu = ryu::Buffer::new();
        let shown: &[u8] = match x {
            0.0 if x.is_sign_negative() => b"-0.0",
            0.0 => b"0.0",
            _ => ryu.format(x).as_bytes(),
        };
        // ryu writes at most 16 bytes for an f32.
        text[..shown.len()].copy_from_slice(shown);
        return shown.len();
    }
    // a = m · 10^(e − 8) with m of 9 digits: e = ⌊log₁₀ a⌋ ∈ [−10, 0].
    let mut e = 0i32;
    while a < POW10_NEG[(-e) as usize] {
        e -= 1;
    }
    // a · 10^(8 − e) is one f64 rounding away from exact (10^k ≤ 10^18 is
    // exact), far below the half unit of the 9th digit that matters.
    let mut m = (a * POW10[(8 - e) as usize] + 0.5) as u32;
    if m >= 1_000_000_000 {
        m /= 10;
        e += 1;
    }
    // Sign, "0." and the leading zeros, then the 9 digits.
    let mut n = 0;
    if x < 0.0 {
        text[0] = b'-';
        n = 1;
    }
    let lead = if e == 0 { 0 } else { (1 - e) as usize };
    text[n..n + 12].copy_from_slice(b"0.0000000000");
    n += lead;
    let mut r = m;
    for pair in (0..4).rev() {
        let d = (r % 100) as usize * 2;
        r /= 100;
        let at = n + 1 + pair * 2;
        text[at..at + 2].copy_from_slice(&DIGIT_PAIRS[d..d + 2]);
    }
    text[n] = b'0' + r as u8;
    let mut end = n + 9;
    while text[end - 1] == b'0' && end > n + 1 {
        end -= 1;
    }
    if e == 0 {
        // d.ddddddd: the point goes after the first digit.
        text.copy_within(n + 1..end, n + 2);
        text[n + 1] = b'.';
        end += 1;
        if end == n + 2 {
            text[end] = b'0';
            end += 1;
        }
    }
    end
}

/// 10⁰, 10⁻¹, … 10⁻¹⁰ (as f64: the comparisons only pick the exponent).
const POW10_NEG: [f64; 11] = [1e0, 1e-1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10];
const DIGIT_PAIRS: &[u8; 200] = b"0001020304050607080910111213141516171819\
2021222324252627282930313233343536373839\
4041424344454647484950515253545556575859\
6061626364656667686970717273747576777879\
8081828384858687888990919293949596979899";

/// The one-pass parser of rows of plain decimals (`-0.0123`, `9.81`, `42`):
/// eight digits at a time with SWAR arithmetic on a u64, so the number of
/// digits costs neither a loop per digit nor a mispredicted branch per field.
mod fast {
    use super::POW10;

    const ONES: u64 = 0x0101_0101_0101_0101;
    const POW10_U64: [u64; 20] = {
        let mut p = [1u64; 20];
        let mut i = 1;
        while i < 20 {
            p[i] = p[i - 1] * 10;
            i += 1;
        }
        p
    };

    /// How many of the (up to 8) bytes at `b[i..]` are ASCII digits, and
    /// their value.
    #[inline(always)]
    fn digits8(b: &[u8], i: usize) -> (u64, usize) {
        let Some(chunk) = b.get(i..i + 8) else {
            // The end of the buffer: byte by byte.
            let mut v = 0u64;
            let mut n = 0;
            while n < 8 && i + n < b.len() && b[i + n].is_ascii_digit() {
                v = v * 10 + u64::from(b[i + n] - b'0');
                n += 1;
            }
            return (v, n);
        };
        let x = u64::from_le_bytes(chunk.try_into().unwrap()) ^ (0x30 * ONES);
        // A byte is a digit iff x < 10 there: bit 7 of (x & 0x7f) + 0x76 and
        // of x itself both clear (no carry crosses a byte: 0x7f + 0x76 < 0x100).
        let non_digit = (((x & (0x7f * ONES)) + 0x76 * ONES) | x) & (0x80 * ONES);
        let n = (non_digit.trailing_zeros() / 8) as usize;
        if n == 0 {
            return (0, 0);
        }
        // Keep the n digits, moved to the top so that the empty places are
        // leading zeros, then combine pairs, quads, octets.
        let v = x << (8 * (8 - n));
        let v = (v & (0x0f * ONES)).wrapping_mul(10 * 256 + 1) >> 8;
        let v = (v & 0x00ff_00ff_00ff_00ff).wrapping_mul(100 * 65536 + 1) >> 16;
        let v = (v & 0x0000_ffff_0000_ffff).wrapping_mul(10000 * (1 << 32) + 1) >> 32;
        (v, n)
    }

    /// A run of up to 19 digits at `b[i..]`: (value, count).
    #[inline(always)]
    fn digits(b: &[u8], mut i: usize) -> (u64, usize) {
        let (mut v, mut n) = digits8(b, i);
        let mut more = n == 8;
        while more && n < 19 {
            i += 8;
            let (w, k) = digits8(b, i);
            // Wrapping: a run this long is refused below anyway.
            v = v.wrapping_mul(POW10_U64[k]).wrapping_add(w);
            n += k;
            more = k == 8;
        }
        (v, n)
    }

    /// One plain decimal at `b[*i..]`, or `None` for anything else.
    #[inline(always)]
    fn decimal(b: &[u8], i: &mut usize) -> Option<f64> {
        let mut p = *i;
        let neg = b.get(p) == Some(&b'-');
        if neg {
            p += 1;
        }
        let (int, n_int) = digits(b, p);
        p += n_int;
        let (mut m, mut n_frac) = (int, 0);
        if b.get(p) == Some(&b'.') {
            let (frac, n) = digits(b, p + 1);
            // Cannot overflow within the 19 digits kept below; beyond, the
            // value is refused there.
            m = int.wrapping_mul(POW10_U64[n.min(19)]).wrapping_add(frac);
            n_frac = n;
            p += 1 + n;
        }
        // Clinger's fast path, as in `parse_f64`: exact digits, exact power.
        if n_int + n_frac == 0 || n_int + n_frac > 19 || m >= 1 << 53 {
            return None;
        }
        *i = p;
        // m < 2⁵³: the signed conversion is one instruction, the unsigned not.
        let v = (m as i64) as f64 / POW10[n_frac];
        // The sign as a bit, not a branch: signs in sensor data are as good
        // as random, and a mispredicted branch costs more than the number.
        Some(f64::from_bits(v.to_bits() | (u64::from(neg) << 63)))
    }

    /// The first `N` fields of the line at the start of `b`, the end of the
    /// first field, and the bytes the line takes with its newline.
    pub(super) fn row<const N: usize>(b: &[u8]) -> Option<([f64; N], usize, usize)> {
        let mut out = [0.0; N];
        let mut p = 0;
        let mut first_end = 0;
        for (k, slot) in out.iter_mut().enumerate() {
            *slot = decimal(b, &mut p)?;
            if k == 0 {
                first_end = p;
            }
            match b.get(p) {
                Some(b',') if k + 1 < N => p += 1,
                _ if k + 1 < N => return None,
                _ => {}
            }
        }
        let used = match b.get(p..)? {
            [b'\n', ..] => p + 1,
            [b'\r', b'\n', ..] => p + 2,
            // Further columns: ignored, up to the newline.
            [b',', rest @ ..] => p + 2 + rest.iter().position(|&c| c == b'\n')?,
            _ => return None,
        };
        Some((out, first_end, used))
    }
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

    /// Row texts of every shape the strict parser sees: plain decimals in
    /// many widths (the fast path's), and what it must leave to the strict one.
    fn row_zoo() -> Vec<String> {
        let mut rows = Vec::new();
        let mut x = 1.234_567_891_234e-9f64;
        let mut k = 0u32;
        while x < 1e12 {
            let y = if k % 3 == 0 { -x } else { x };
            rows.push(format!("{:.6},{},{:.3},{:.1},{:.9},{},{:.4}", y, y as f32, y, -y, y / 1e3, y as f32 * 0.5, y));
            rows.push(format!("{y},{:e},{},{:.12},{:.19},0,-0", y as f32, 1.0 / x, y, x.fract()));
            rows.push(format!("{:.12},{:.3},0,-0,00012.5000,.5,{}", y, y, -y as f32));
            rows.push(format!("{:.0},5.,-.5,{},{} ,1e-3, {y}", y, y as f32, y));
            rows.push(format!("{y},{y},{y},{y},{y},{y},{y},extra,columns"));
            rows.push(format!("{y},{y},{y},{y},{y},{y},{y}\r"));
            x *= 1.618;
            k += 1;
        }
        rows.extend(
            [
                "1,2,3,4,5,6",
                "1,2,3,4,5,6,",
                "",
                "1,2,3,4,5,6,7,",
                "12345678901234567890,1,2,3,4,5,6",
                "1234567890123456789,0.1234567890123456789,1,2,3,4,5",
                "99999999999999999999.5,1,2,3,4,5,6",
                "+1,2,3,4,5,6,7",
                "1,2,3,4,5,6,nan",
                "1,2,3,4,5,6,inf",
                "-,1,2,3,4,5,6",
                "1.2.3,1,2,3,4,5,6",
                "0x10,1,2,3,4,5,6",
                "9007199254740993,9007199254740992,1,2,3,4,5",
            ]
            .map(String::from),
        );
        rows
    }

    #[test]
    fn the_fast_path_agrees_with_the_strict_parser() {
        let mut fast_rows = 0;
        for row in row_zoo() {
            let line = format!("{row}\n9,9,9,9,9,9,9\n");
            let strict = parse_row::<7>(row.trim_end_matches('\r').as_bytes(), 2);
            if let Some((values, first_end, used)) = fast::row::<7>(line.as_bytes()) {
                fast_rows += 1;
                let strict = strict.unwrap_or_else(|e| panic!("`{row}`: fast gave {values:?}, strict {e}"));
                assert_eq!(values.map(f64::to_bits), strict.map(f64::to_bits), "`{row}`");
                assert_eq!(&line[..first_end], row.split(',').next().unwrap(), "`{row}`");
                assert_eq!(used, row.len() + 1, "`{row}`");
            }
        }
        // Most of the zoo is plain decimals: the fast path must take them.
        assert!(fast_rows > 150, "fast path took only {fast_rows} rows");
    }

    #[test]
    fn rows_across_buffer_fills_read_the_same() {
        let mut text = String::from("t,a,b,c,d,e,f\n");
        for row in row_zoo() {
            if parse_row::<7>(row.trim_end_matches('\r').as_bytes(), 2).is_ok() {
                text.push_str(&row);
                text.push('\n');
            }
        }
        let read = |capacity: usize| {
            let input = std::io::BufReader::with_capacity(capacity, text.as_bytes());
            let mut rows = NumericRows::new(input, ["t", "a", "b", "c", "d", "e", "f"]).unwrap();
            let mut out = Vec::new();
            while let Some(r) = rows.next_row() {
                out.push((r.unwrap().map(f64::to_bits), rows.first_field().to_vec(), rows.line()));
            }
            out
        };
        let whole = read(1 << 20);
        assert!(whole.len() > 300);
        // A last row without its newline is a row too.
        let cut = text.trim_end_matches('\n').to_string();
        let input = std::io::BufReader::new(cut.as_bytes());
        let mut rows = NumericRows::new(input, ["t", "a", "b", "c", "d", "e", "f"]).unwrap();
        let mut n = 0;
        while let Some(r) = rows.next_row() {
            assert_eq!(r.unwrap().map(f64::to_bits), whole[n].0);
            n += 1;
        }
        assert_eq!(n, whole.len());
        // Small buffers cut rows, and numbers, at every position.
        for capacity in [7, 13, 64, 100] {
            assert_eq!(read(capacity), whole, "buffer of {capacity}");
        }
        for (k, (_, first, line)) in whole.iter().enumerate() {
            assert_eq!(*line, k + 2);
            assert!(!first.is_empty() && !first.contains(&b','));
        }
    }

    #[test]
    fn written_f32_reads_back_the_same_value() {
        let mut checked = 0;
        let mut check = |x: f32| {
            let mut out = [0u8; 24];
            let n = write_f32(x, &mut out);
            let text = std::str::from_utf8(&out[..n]).unwrap();
            let back: f32 = text.parse().unwrap_or_else(|e| panic!("{x:e}: `{text}` {e}"));
            assert_eq!(back.to_bits(), x.to_bits(), "{x:e} wrote `{text}`");
            if (1e-10..10.0).contains(&x.abs()) {
                let significant = text.trim_start_matches('-').trim_start_matches(['0', '.']).replace('.', "");
                assert!(significant.len() <= 9 && !text.contains('e'), "{x:e}: `{text}`");
            }
            checked += 1;
        };
        // Every 2999th f32 from 1e-12 to 20, both signs, and the edges.
        let (lo, hi) = (1e-12f32.to_bits(), 20f32.to_bits());
        for bits in (lo..hi).step_by(2999) {
            check(f32::from_bits(bits));
            check(-f32::from_bits(bits));
        }
        for x in [0.0, -0.0, 1.0, -1.0, 0.5, 0.1, 1e-10, 9.999_999, 0.999_999_94, 1e-11, 1e30, f32::MIN_POSITIVE] {
            check(x);
        }
        assert!(checked > 200_000);
        let text = |x: f32| {
            let mut out = Vec::new();
            push_f32_fields(&mut out, &[x]);
            String::from_utf8(out).unwrap().trim_start_matches(',').trim_end().to_string()
        };
        assert_eq!(text(1.0), "1.0");
        assert_eq!(text(-0.5), "-0.5");
        assert_eq!(text(0.0), "0.0");
        assert_eq!(text(0.707_106_77), "0.707106769");
        assert_eq!(text(1.2345e-5), "0.000012345");
        assert_eq!(text(-3.0e-7), "-0.000000300000011");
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
