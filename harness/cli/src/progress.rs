//! Progress bars (indicatif) on stderr for the long commands: shown only
//! when stderr is a terminal and neither `--json` nor `--quiet` was given.
//! `HIL_PROGRESS=always` draws them on any stderr (what a test uses to see
//! that a command draws one, and that `--json` silences it);
//! `HIL_PROGRESS=never` hides them everywhere.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::{IsTerminal, Write};
use std::time::Duration;

/// A progress bar, or nothing when progress is not shown.
pub struct Progress(Option<ProgressBar>);

/// Whether progress is shown: not under `--json` or `--quiet`, and only on
/// a terminal unless `HIL_PROGRESS` says otherwise.
pub fn wanted(json: bool, quiet: bool) -> bool {
    if json || quiet {
        return false;
    }
    match std::env::var("HIL_PROGRESS").as_deref() {
        Ok("always") => true,
        Ok("never") => false,
        _ => std::io::stderr().is_terminal(),
    }
}

fn target() -> ProgressDrawTarget {
    if std::io::stderr().is_terminal() {
        ProgressDrawTarget::stderr()
    } else {
        ProgressDrawTarget::term_like(Box::new(Lines))
    }
}

impl Progress {
    /// A bar of `len` steps of `unit`, prefixed `what`.
    pub fn bar(show: bool, len: u64, what: &str, unit: &str) -> Self {
        if !show {
            return Progress(None);
        }
        let template = format!("{{prefix}} [{{bar:30}}] {{pos}}/{{len}} {unit} ({{elapsed}}, eta {{eta}}) {{msg}}");
        let style = ProgressStyle::with_template(&template)
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> ");
        let pb = ProgressBar::with_draw_target(Some(len), target()).with_style(style).with_prefix(what.to_string());
        pb.enable_steady_tick(Duration::from_millis(250));
        Progress(Some(pb))
    }

    /// A spinner for work of unknown length.
    pub fn spinner(show: bool, what: &str) -> Self {
        if !show {
            return Progress(None);
        }
        let style = ProgressStyle::with_template("{spinner} {prefix} ({elapsed}) {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_spinner());
        let pb = ProgressBar::with_draw_target(None, target()).with_style(style).with_prefix(what.to_string());
        pb.enable_steady_tick(Duration::from_millis(250));
        Progress(Some(pb))
    }

    pub fn set_position(&self, pos: u64) {
        if let Some(pb) = &self.0 {
            pb.set_position(pos);
        }
    }

    pub fn inc(&self, n: u64) {
        if let Some(pb) = &self.0 {
            pb.inc(n);
        }
    }

    pub fn set_message(&self, msg: impl Into<String>) {
        if let Some(pb) = &self.0 {
            pb.set_message(msg.into());
        }
    }

    /// A line on stderr above the bar (or just on stderr).
    pub fn println(&self, line: &str) {
        match &self.0 {
            Some(pb) => pb.suspend(|| eprintln!("{line}")),
            None => eprintln!("{line}"),
        }
    }

    pub fn finish(&self) {
        if let Some(pb) = &self.0 {
            pb.finish_and_clear();
        }
    }
}

impl Drop for Progress {
    fn drop(&mut self) {
        self.finish();
    }
}

/// A draw target for a stderr that is not a terminal (`HIL_PROGRESS=always`):
/// each redraw as a plain line.
#[derive(Debug)]
struct Lines;

impl indicatif::TermLike for Lines {
    fn width(&self) -> u16 {
        100
    }
    fn move_cursor_up(&self, _n: usize) -> std::io::Result<()> {
        Ok(())
    }
    fn move_cursor_down(&self, _n: usize) -> std::io::Result<()> {
        Ok(())
    }
    fn move_cursor_right(&self, _n: usize) -> std::io::Result<()> {
        Ok(())
    }
    fn move_cursor_left(&self, _n: usize) -> std::io::Result<()> {
        Ok(())
    }
    fn write_line(&self, s: &str) -> std::io::Result<()> {
        writeln!(std::io::stderr(), "{s}")
    }
    fn write_str(&self, s: &str) -> std::io::Result<()> {
        write!(std::io::stderr(), "{s}")
    }
    fn clear_line(&self) -> std::io::Result<()> {
        Ok(())
    }
    fn flush(&self) -> std::io::Result<()> {
        std::io::stderr().flush()
    }
}
