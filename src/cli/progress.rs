//! Terminal progress bars drawn from the library's progress [`Observer`].

use std::io::IsTerminal;
use std::sync::Mutex;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use sfm_place::placement::Observer;

/// A progress bar on stderr with the given template; draws nothing when stderr is not a
/// terminal or when disabled.
pub struct Bar {
    template: &'static str,
    enabled: bool,
    message: String,
    clear_when_short: bool,
    bar: Mutex<Option<ProgressBar>>,
}

impl Bar {
    /// A bar drawn with `template` (an indicatif template) when `enabled`.
    pub fn new(enabled: bool, template: &'static str) -> Self {
        Bar {
            template,
            enabled: enabled && std::io::stderr().is_terminal(),
            message: String::new(),
            clear_when_short: false,
            bar: Mutex::new(None),
        }
    }

    /// The text of the template's `{msg}`. Defaults to none.
    pub fn with_message(mut self, message: impl Into<String>) -> Self {
        self.message = message.into();
        self
    }

    /// Clears the bar at the end even when fewer units than the total were done (the
    /// total is an upper bound, e.g. an evaluation budget). Defaults to leaving an
    /// unfinished bar on screen (an interrupted sweep).
    pub fn clearing_when_short(mut self) -> Self {
        self.clear_when_short = true;
        self
    }

    fn with(&self, f: impl FnOnce(&mut Option<ProgressBar>)) {
        let mut guard = self.bar.lock().unwrap_or_else(|p| p.into_inner());
        f(&mut guard);
    }
}

impl Observer for Bar {
    fn start(&self, total: u64, done: u64) {
        if !self.enabled {
            return;
        }
        let bar = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr());
        let style = ProgressStyle::with_template(self.template)
            .unwrap_or_else(|_| ProgressStyle::default_bar());
        bar.set_style(style);
        bar.set_message(self.message.clone());
        bar.set_position(done);
        bar.reset_eta();
        self.with(|b| *b = Some(bar));
    }

    fn advance(&self, n: u64) {
        self.with(|b| {
            if let Some(bar) = b {
                bar.inc(n);
            }
        });
    }

    fn finish(&self) {
        self.with(|b| {
            if let Some(bar) = b.take() {
                if self.clear_when_short || bar.position() >= bar.length().unwrap_or(0) {
                    bar.finish_and_clear();
                } else {
                    bar.abandon();
                }
            }
        });
    }
}
