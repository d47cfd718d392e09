//! The headers of a file the page downloads.

use axum::http::{header, HeaderValue};

/// The headers of a CSV file downloaded as `name` (each character but letters, digits and
/// `-_.` written `_`, so that no name can break the header).
pub(crate) fn csv_download(name: &str) -> [(header::HeaderName, HeaderValue); 2] {
    let name: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "-_.".contains(c) {
                c
            } else {
                '_'
            }
        })
        .collect();
    let disposition = HeaderValue::from_str(&format!("attachment; filename=\"{name}\""))
        .unwrap_or_else(|_| HeaderValue::from_static("attachment"));
    [
        (
            header::CONTENT_TYPE,
            HeaderValue::from_static("text/csv; charset=utf-8"),
        ),
        (header::CONTENT_DISPOSITION, disposition),
    ]
}
