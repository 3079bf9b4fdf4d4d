//! The check every reader test makes of a refusal: one line, naming the file, saying why.

use std::fmt::Display;
use std::path::Path;

/// The error of `r`, checked to be one line naming `file` and containing `want`.
pub fn one_line_error<T, E: Display>(r: Result<T, E>, file: &Path, want: &str) -> String {
    let msg = match r {
        Ok(_) => panic!("expected an error naming {} ({want})", file.display()),
        Err(e) => e.to_string(),
    };
    assert!(!msg.contains('\n'), "not one line: {msg}");
    assert!(
        msg.contains(&file.display().to_string()),
        "does not name {}: {msg}",
        file.display()
    );
    assert!(msg.contains(want), "`{want}` missing from: {msg}");
    msg
}
