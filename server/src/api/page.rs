//! A list's page, as every list route takes it.

use super::error::{ApiError, ApiResult};

/// The largest page a list returns.
pub const MAX_PAGE: i64 = 500;

/// A list page from `?limit=&offset=` (defaults 100 and 0).
pub fn page_of(limit: Option<i64>, offset: Option<i64>) -> ApiResult<(i64, i64)> {
    let limit = limit.unwrap_or(100);
    let offset = offset.unwrap_or(0);
    if !(1..=MAX_PAGE).contains(&limit) {
        return Err(ApiError::unprocessable(format!("`limit` must be between 1 and {MAX_PAGE}")));
    }
    if offset < 0 {
        return Err(ApiError::unprocessable("`offset` must not be negative"));
    }
    Ok((limit, offset))
}
