//! JSON spellings that both the API's requests and the stored types accept
//! (here, below both, so neither imports the other for them).

/// An optional integer that also takes its JSON Schema spellings: `7` and
/// `7.0` are the same integer there (a client in JavaScript may well send
/// the latter); `7.5` is refused.
pub fn integer<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Option<i64>, D::Error> {
    use serde::Deserialize;
    match Option::<serde_json::Number>::deserialize(d)? {
        None => Ok(None),
        Some(n) => match (n.as_i64(), n.as_f64()) {
            (Some(i), _) => Ok(Some(i)),
            (None, Some(f)) if f.fract() == 0.0 && f.abs() < 9.0e15 => Ok(Some(f as i64)),
            _ => Err(serde::de::Error::custom(format!("expected an integer, found {n}"))),
        },
    }
}
