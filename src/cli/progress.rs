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
    bar: Mutex<Option<ProgressBar>>,
}

impl Bar {
    /// A bar drawn with `template` (an indicatif template) when `enabled`.
    pub fn new(enabled: bool, template: &'static str) -> Self {
        Bar {
            template,
            enabled: enabled && std::io::stderr().is_terminal(),
            bar: Mutex::new(None),
        }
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
                if bar.position() >= bar.length().unwrap_or(0) {
                    bar.finish_and_clear();
                } else {
                    bar.abandon();
                }
            }
        });
    }
}
