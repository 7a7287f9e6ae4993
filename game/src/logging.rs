//! Log output on stderr: which messages print (`-v`, `-q`, `RUST_LOG`) and how they
//! look (`warning: ...`, `error: ...`, plain text for progress messages).
//!
//! The level is `info` by default. `-q` lowers it to `warn` (progress messages and
//! bars go), `-qq` to `error`; `-v` raises it to `debug`, `-vv` to `trace`. Without
//! `-v` or `-q`, a non-empty `RUST_LOG` (tracing's filter syntax, e.g.
//! `engine::caustics=debug`) decides instead. A command's own failure is printed by
//! `main` whatever the level.

use std::fmt;

use anyhow::{Context, Result};
use tracing::{Event, Level, Subscriber};
use tracing_subscriber::EnvFilter;
use tracing_subscriber::fmt::format::Writer;
use tracing_subscriber::fmt::{FmtContext, FormatEvent, FormatFields};
use tracing_subscriber::registry::LookupSpan;

/// The filter the flags and the environment ask for: `verbose` and `quiet` count the
/// `-v` and `-q` flags, `rust_log` is the value of `RUST_LOG` if set.
pub fn filter(verbose: u8, quiet: u8, rust_log: Option<&str>) -> Result<EnvFilter> {
    let level = match (verbose, quiet) {
        (0, 0) => match rust_log.map(str::trim).filter(|s| !s.is_empty()) {
            Some(directives) => {
                return EnvFilter::try_new(directives).with_context(|| format!("RUST_LOG={directives:?}"));
            }
            None => "info",
        },
        (1, _) => "debug",
        (v, _) if v >= 2 => "trace",
        (_, 1) => "warn",
        _ => "error",
    };
    Ok(EnvFilter::new(level))
}

/// Sends log messages at or above `filter` to stderr, one line each.
pub fn init(filter: EnvFilter) {
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_env_filter(filter)
        .event_format(Plain)
        .init();
}

/// Whether progress (bars, "baking ..." lines) should be drawn: info messages pass.
pub fn show_progress() -> bool {
    tracing::enabled!(Level::INFO)
}

/// `error: `, `warning: ` or no prefix for info, then the message; debug and trace
/// lines also name the module they come from.
struct Plain;

impl<S, N> FormatEvent<S, N> for Plain
where
    S: Subscriber + for<'a> LookupSpan<'a>,
    N: for<'a> FormatFields<'a> + 'static,
{
    fn format_event(&self, ctx: &FmtContext<'_, S, N>, mut writer: Writer<'_>, event: &Event<'_>) -> fmt::Result {
        let metadata = event.metadata();
        match *metadata.level() {
            Level::ERROR => write!(writer, "error: ")?,
            Level::WARN => write!(writer, "warning: ")?,
            Level::INFO => {}
            Level::DEBUG => write!(writer, "debug: {}: ", metadata.target())?,
            Level::TRACE => write!(writer, "trace: {}: ", metadata.target())?,
        }
        ctx.field_format().format_fields(writer.by_ref(), event)?;
        writeln!(writer)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flags_win_over_rust_log_and_bad_filters_are_refused() {
        let text = |v, q, env| filter(v, q, env).map(|f| f.to_string());
        assert_eq!(text(0, 0, None).expect("default"), "info");
        assert_eq!(text(0, 0, Some("  ")).expect("empty is unset"), "info");
        assert_eq!(text(0, 0, Some("engine=debug")).expect("env"), "engine=debug");
        assert_eq!(text(0, 1, Some("engine=debug")).expect("-q"), "warn");
        assert_eq!(text(0, 2, None).expect("-qq"), "error");
        assert_eq!(text(1, 0, None).expect("-v"), "debug");
        assert_eq!(text(3, 0, None).expect("-vvv"), "trace");
        let error = filter(0, 0, Some("engine=loud")).expect_err("bad level");
        assert!(format!("{error:#}").contains("RUST_LOG"), "{error:#}");
    }
}
