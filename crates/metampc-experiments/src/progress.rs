//! Progress of the long computations (data collection, meta-training, trials), reported as they
//! go to wherever the caller wants it: nowhere ([`Quiet`]), terminal bars ([`Bars`], what the
//! examples use), or a callback (how Python's `progress=` receives it, for a tqdm bar in a
//! notebook or a function of the user's).
//!
//! The same path carries the cancellation of the computation: [`Progress::interrupt`] is what
//! the long loops ask whether to stop (never, unless the sink says otherwise; the Python
//! bindings make it Ctrl-C).
//!
//! Reporting never changes a result: parallel stages report each finished unit from whichever
//! thread finished it, so `done` may arrive out of order, and implementations take the largest.

use std::sync::Mutex;
use std::time::Duration;

use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};
use metampc_core::interrupt::{Interrupt, Never};

/// Where progress goes.
pub trait Progress: Sync {
    /// `done` of `total` units of `stage` are finished (`"meta-training cartpole"` iterations,
    /// `"data quadrotor"` tasks, `"trials cartpole"` episodes); `metrics` are the latest numbers
    /// worth showing, such as the meta-loss.
    fn update(&self, stage: &str, done: u64, total: u64, metrics: &[(&str, f64)]);
    /// A line worth telling: a cache hit, the time a phase took.
    fn message(&self, text: &str);
    /// What the long loops ask whether to stop, between units of well under 100 ms (a
    /// meta-iteration, a control step, an optimizer step). Default: never.
    fn interrupt(&self) -> &dyn Interrupt {
        &Never
    }
}

/// `progress` with its reports, stopped by `interrupt`: how a caller adds cancellation to a
/// sink that has none.
pub struct Interruptible<'a> {
    /// Where the reports go.
    pub progress: &'a dyn Progress,
    /// What stops the computation.
    pub interrupt: &'a dyn Interrupt,
}

impl Progress for Interruptible<'_> {
    fn update(&self, stage: &str, done: u64, total: u64, metrics: &[(&str, f64)]) {
        self.progress.update(stage, done, total, metrics);
    }
    fn message(&self, text: &str) {
        self.progress.message(text);
    }
    fn interrupt(&self) -> &dyn Interrupt {
        self.interrupt
    }
}

/// No progress at all.
#[derive(Clone, Copy, Debug, Default)]
pub struct Quiet;

impl Progress for Quiet {
    fn update(&self, _stage: &str, _done: u64, _total: u64, _metrics: &[(&str, f64)]) {}
    fn message(&self, _text: &str) {}
}

/// One indicatif bar per stage on stderr. When stderr is not a terminal the bars are hidden and
/// only the messages are printed, a line each.
pub struct Bars {
    multi: MultiProgress,
    bars: Mutex<Vec<(String, ProgressBar)>>,
}

impl Default for Bars {
    fn default() -> Self {
        Self::new()
    }
}

impl Bars {
    /// Bars on stderr.
    pub fn new() -> Self {
        Self { multi: MultiProgress::with_draw_target(ProgressDrawTarget::stderr()), bars: Mutex::new(Vec::new()) }
    }

    fn bar(&self, stage: &str, total: u64) -> ProgressBar {
        let mut bars = self.bars.lock().unwrap_or_else(|p| p.into_inner());
        if let Some((_, bar)) = bars.iter().find(|(s, _)| s == stage) {
            return bar.clone();
        }
        let style = ProgressStyle::with_template("{prefix:<28} [{bar:30}] {pos}/{len} {msg} ({elapsed}, ETA {eta})")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("#>-");
        let bar = self.multi.add(ProgressBar::new(total).with_style(style).with_prefix(stage.to_string()));
        bar.enable_steady_tick(Duration::from_millis(500));
        bars.push((stage.to_string(), bar.clone()));
        bar
    }
}

impl Progress for Bars {
    fn update(&self, stage: &str, done: u64, total: u64, metrics: &[(&str, f64)]) {
        let bar = self.bar(stage, total);
        bar.set_position(done.max(bar.position()));
        if !metrics.is_empty() {
            let text: Vec<String> = metrics.iter().map(|(name, v)| format!("{name} {v:.3e}")).collect();
            bar.set_message(text.join(", "));
        }
        if done >= total {
            bar.finish();
        }
    }

    fn message(&self, text: &str) {
        if self.multi.is_hidden() {
            eprintln!("{text}");
        } else {
            let _ = self.multi.println(text);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Collects what it is told, to check what the pipeline reports.
    #[derive(Default)]
    pub(crate) struct Recorded(pub Mutex<Vec<(String, u64, u64)>>);

    impl Progress for Recorded {
        fn update(&self, stage: &str, done: u64, total: u64, _metrics: &[(&str, f64)]) {
            self.0.lock().unwrap().push((stage.to_string(), done, total));
        }
        fn message(&self, _text: &str) {}
    }

    #[test]
    fn an_interrupt_stops_the_long_loops_and_writes_nothing() {
        use metampc_core::interrupt::Flag;
        let flag = Flag::new();
        flag.set();
        let stopped = Interruptible { progress: &Quiet, interrupt: &flag };
        assert!(stopped.interrupt().requested() && !Quiet.interrupt().requested());
        let collection = crate::dataset::VanDerPolCollection { mus: vec![0.2, 0.5], ..Default::default() };
        let err = crate::dataset::collect_van_der_pol_interruptible(&collection, &flag).unwrap_err();
        assert!(matches!(err, crate::ExperimentError::Interrupted(_)), "{err}");
        let data = crate::dataset::collect_van_der_pol(&collection).unwrap();
        let dir = std::env::temp_dir().join(format!("metampc-interrupt-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let config = crate::metatrain::MetaTrainingConfig {
            layer_sizes: vec![2, 8, 1],
            iterations: 50,
            k: 10,
            ..crate::paper::PaperConfig::default().vdp_meta
        };
        let err = crate::metatrain::meta_train("vdp", &data, &config, &dir, &stopped).unwrap_err();
        assert!(matches!(err, crate::ExperimentError::Interrupted(_)), "{err}");
        let left: Vec<_> =
            std::fs::read_dir(&dir).map(|d| d.flatten().map(|e| e.file_name()).collect()).unwrap_or_default();
        assert!(left.is_empty(), "{left:?}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn bars_take_the_largest_done_and_finish() {
        let bars =
            Bars { multi: MultiProgress::with_draw_target(ProgressDrawTarget::hidden()), bars: Mutex::default() };
        bars.update("trials", 3, 5, &[]);
        bars.update("trials", 2, 5, &[("loss", 1.0)]);
        assert_eq!(bars.bar("trials", 5).position(), 3);
        bars.update("trials", 5, 5, &[]);
        assert!(bars.bar("trials", 5).is_finished());
        let r = Recorded::default();
        r.update("x", 1, 2, &[]);
        assert_eq!(r.0.lock().unwrap().len(), 1);
    }
}
