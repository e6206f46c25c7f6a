//! Reading the project's input files (scenarios, sweeps, tables), the one place where amfc-core
//! touches the file system, so the command line and Python read them the same way: a cap on
//! the size ([`MAX_INPUT_BYTES`]) and only regular files, so `/dev/zero` or a fifo cannot make
//! a read run forever.

use std::io::Read;
use std::path::Path;

use crate::error::{Error, Result};

/// The largest input file amfc reads (10 MiB): a scenario or sweep is a few kB, a table of a
/// measured profile at most a few MB.
pub const MAX_INPUT_BYTES: u64 = 10 * 1024 * 1024;

/// The text of the regular file `path`, read as UTF-8 and capped at [`MAX_INPUT_BYTES`]; `what`
/// names it in the error (`cannot read scenario: ...`), to which the caller adds the path (as
/// [`crate::scenario::describe_error`] does).
pub fn read_text(path: &Path, what: &str) -> Result<String> {
    let fail = |why: String| Error::parse(format!("cannot read {what}: {why}"));
    let meta = std::fs::metadata(path).map_err(|e| fail(e.to_string()))?;
    if !meta.is_file() && !meta.is_dir() {
        // A device or a fifo: its read might never end. (A directory fails to read below.)
        return Err(fail(
            "not a regular file (a device, a fifo or a socket)".into(),
        ));
    }
    let file = std::fs::File::open(path).map_err(|e| fail(e.to_string()))?;
    read_capped(file, what).map_err(|e| match e {
        Error::Parse { message, .. } => fail(message),
        other => other,
    })
}

/// The text of `reader` (a file, standard input), capped at [`MAX_INPUT_BYTES`].
pub fn read_capped(reader: impl Read, what: &str) -> Result<String> {
    let mut bytes = Vec::new();
    reader
        .take(MAX_INPUT_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| Error::parse(e.to_string()))?;
    if bytes.len() as u64 > MAX_INPUT_BYTES {
        return Err(Error::parse(format!(
            "the {what} is larger than {MAX_INPUT_BYTES} bytes (10 MiB)"
        )));
    }
    String::from_utf8(bytes).map_err(|e| {
        Error::parse(format!(
            "stream did not contain valid UTF-8 (the {what}'s byte {} is not)",
            e.utf8_error().valid_up_to()
        ))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_text_and_refuses_what_is_not_a_small_regular_file() {
        let dir = std::env::temp_dir().join(format!("amfc-files-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let ok = dir.join("s.toml");
        std::fs::write(&ok, "name = \"x\"\n").unwrap();
        assert_eq!(read_text(&ok, "scenario").unwrap(), "name = \"x\"\n");
        let msg = read_text(&dir, "scenario").unwrap_err().to_string();
        assert!(msg.contains("Is a directory"), "{msg}");
        let msg = read_text(&dir.join("missing.toml"), "scenario")
            .unwrap_err()
            .to_string();
        assert!(msg.starts_with("cannot read scenario: "), "{msg}");
        let msg = read_text(Path::new("/dev/zero"), "scenario")
            .unwrap_err()
            .to_string();
        assert!(msg.contains("not a regular file"), "{msg}");
        let big = std::io::repeat(b'a').take(MAX_INPUT_BYTES + 10);
        let msg = read_capped(big, "sweep").unwrap_err().to_string();
        assert!(msg.contains("larger than 10485760 bytes"), "{msg}");
        let msg = read_capped(&[0xff, 0xfe][..], "table")
            .unwrap_err()
            .to_string();
        assert!(msg.contains("stream did not contain valid UTF-8"), "{msg}");
        std::fs::remove_dir_all(&dir).ok();
    }
}
