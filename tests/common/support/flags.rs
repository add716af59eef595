//! The command line of the examples: flags and sizes.

use bevy::prelude::*;

/// The value following `flag` on the command line, if any.
pub fn arg_value(flag: &str) -> Option<String> {
    let args: Vec<String> = std::env::args().collect();
    args.iter()
        .position(|a| a == flag)
        .and_then(|i| args.get(i + 1).cloned())
}

/// Whether `flag` is on the command line.
pub fn has_flag(flag: &str) -> bool {
    std::env::args().any(|a| a == flag)
}

/// Parses `WxH`.
pub fn parse_size(text: &str) -> Option<UVec2> {
    let (w, h) = text.split_once('x')?;
    Some(UVec2::new(w.parse().ok()?, h.parse().ok()?))
}
