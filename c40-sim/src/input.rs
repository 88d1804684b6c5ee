//! Reading the files a user gives (scenes, topologies, motion scripts) with a bound on
//! their size: a path such as `/dev/zero`, or a wrong file of many gigabytes, must end in
//! a clear error, not in reading until memory runs out.

use std::io::Read;
use std::path::Path;

/// Reads at most `limit` bytes of `path`; a longer file is an error that says so (the
/// reading stops one byte past the limit).
///
/// # Errors
/// The file cannot be opened or read, or it is longer than `limit` bytes.
pub fn read_bounded(path: &Path, limit: u64) -> std::io::Result<Vec<u8>> {
    let mut bytes = Vec::new();
    std::fs::File::open(path)?
        .take(limit + 1)
        .read_to_end(&mut bytes)?;
    if bytes.len() as u64 > limit {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!("the file is longer than {limit} bytes (the most this reader takes)"),
        ));
    }
    Ok(bytes)
}

/// [`read_bounded`], as UTF-8 text.
///
/// # Errors
/// As [`read_bounded`], or the bytes are not UTF-8.
pub fn read_bounded_text(path: &Path, limit: u64) -> std::io::Result<String> {
    String::from_utf8(read_bounded(path, limit)?).map_err(|e| {
        std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!("the file is not UTF-8 text ({e})"),
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_file_past_the_bound_is_an_error_and_reading_stops() {
        // /dev/zero never ends: the bound is what stops the reading.
        let e = read_bounded(Path::new("/dev/zero"), 1000).unwrap_err();
        assert!(e.to_string().contains("longer than 1000 bytes"), "{e}");
        let p = std::env::temp_dir().join(format!("ppds-bounded-{}", std::process::id()));
        std::fs::write(&p, b"12345").unwrap();
        assert_eq!(read_bounded(&p, 5).unwrap(), b"12345");
        assert!(read_bounded(&p, 4).is_err());
        assert_eq!(read_bounded_text(&p, 5).unwrap(), "12345");
        std::fs::write(&p, [0xFF, 0xFE]).unwrap();
        assert!(read_bounded_text(&p, 5)
            .unwrap_err()
            .to_string()
            .contains("UTF-8"));
        let _ = std::fs::remove_file(&p);
    }
}
