//! Validation of every experiment setting, nested ones included, and strict reading of configs.
//!
//! Each config's `validate` checks ranges (a duration or trial count that could not mean
//! anything is refused, not run), finiteness, and the sizes of [`metampc_core::limits`]
//! (`duration / dt` at most `MAX_STEPS`, counts at most `MAX_COUNT`, ...), and calls the
//! `validate` of the member crates' settings it holds (adapter, MPC, MAML). The entry points
//! (`vanderpol::run`, `robots::run`, the collections, `meta_train`, `paper::run`) call them
//! first, so a bad setting is a typed error before any work starts.
//!
//! [`with_overrides`] lays a partial config (only the keys a caller gives, at any depth) over
//! the defaults and reads the result strictly: what the Python bindings and config files use.
//!
//! [`from_value_strict`] reads a config from JSON and refuses any key the target type does not
//! have, at every depth (inside lists of controllers and task dicts too): the value is read, written
//! back, and every key of the input must be in what was written.

use metampc_core::{InvalidSetting, limits};
use serde::Serialize;
use serde::de::DeserializeOwned;
use serde_json::Value;

use crate::dataset::{CollectionConfig, VanDerPolCollection};
use crate::error::{ExperimentError, Result};
use crate::metatrain::MetaTrainingConfig;
use crate::paper::PaperConfig;
use crate::robots::RobotExperimentConfig;
use crate::vanderpol::VanDerPolConfig;

fn refuse(name: &'static str, value: impl std::fmt::Display, rule: &str) -> ExperimentError {
    ExperimentError::from(InvalidSetting::value(name, value, rule))
}

/// `Err` unless `v` is finite and `> 0`.
fn positive(name: &'static str, v: f64) -> Result<()> {
    if v.is_finite() && v > 0.0 { Ok(()) } else { Err(refuse(name, v, "must be positive and finite")) }
}

/// `Err` unless `v` is finite and `>= 0`.
fn non_negative(name: &'static str, v: f64) -> Result<()> {
    if v.is_finite() && v >= 0.0 { Ok(()) } else { Err(refuse(name, v, "must be finite and >= 0")) }
}

/// `Err` unless `v` is finite.
fn finite(name: &'static str, v: f64) -> Result<()> {
    if v.is_finite() { Ok(()) } else { Err(refuse(name, v, "must be finite")) }
}

/// `Err` unless `1 <= v <= MAX_COUNT`.
fn at_least_one(name: &'static str, v: usize) -> Result<()> {
    if v == 0 {
        return Err(refuse(name, v, "must be at least 1"));
    }
    limits::count(name, v)?;
    Ok(())
}

/// A duration and its step: both positive and finite, and `duration / dt <= MAX_STEPS`.
fn duration_and_step(name: &'static str, duration: f64, dt: f64) -> Result<usize> {
    positive(name, duration)?;
    positive("dt", dt)?;
    Ok(limits::steps_in(name, duration, dt)?)
}

impl VanDerPolConfig {
    /// Checks every setting.
    pub fn validate(&self) -> Result<()> {
        for (name, v) in [("mu_true", self.mu_true), ("mu_nominal", self.mu_nominal)] {
            non_negative(name, v)?;
        }
        for (i, v) in self.x0.iter().enumerate() {
            if !v.is_finite() {
                return Err(refuse("x0", format!("x0[{i}] = {v}"), "must be finite"));
            }
        }
        let steps = duration_and_step("duration", self.duration, self.dt)?;
        at_least_one("horizon_steps", self.horizon_steps)?;
        limits::steps("duration + horizon", steps + self.horizon_steps)?;
        at_least_one("k", self.k)?;
        limits::iterations("epochs_mlp", self.epochs_mlp)?;
        limits::iterations("epochs_meta", self.epochs_meta)?;
        positive("lr", self.lr)?;
        non_negative("prediction_noise_std", self.prediction_noise_std)?;
        non_negative("label_noise_std", self.label_noise_std)?;
        at_least_one("trials", self.trials)?;
        Ok(())
    }
}

impl RobotExperimentConfig {
    /// Checks every setting, the adapter's and the MPC's included. The control period is the
    /// robot's (50 Hz for both plants), so `duration` is bounded at that rate.
    pub fn validate(&self) -> Result<()> {
        at_least_one("trials", self.trials)?;
        duration_and_step("duration", self.duration, 0.02)?;
        if self.controllers.is_empty() {
            return Err(refuse("controllers", "[]", "must name at least one controller"));
        }
        limits::count("controllers", self.controllers.len())?;
        self.adaptation.validate()?;
        for (i, s) in self.noise_std.iter().enumerate() {
            if !(s.is_finite() && *s >= 0.0) {
                return Err(refuse("noise_std", format!("noise_std[{i}] = {s}"), "must be finite and >= 0"));
            }
        }
        non_negative("success_norm", self.success_norm)?;
        non_negative("settle_threshold", self.settle_threshold)?;
        self.mpc.validate()?;
        // The initial states depend on the robot's dimension: `validate_for` checks them.
        if let Some(u) = &self.protocol.input_reference {
            if let Some(v) = u.iter().find(|v| !v.is_finite()) {
                return Err(refuse("protocol.input_reference", v, "must be finite"));
            }
        }
        at_least_one("physics_substeps", self.physics_substeps)?;
        limits::substeps("physics_substeps", self.physics_substeps)?;
        positive("gravity", self.gravity)?;
        Ok(())
    }
}

impl CollectionConfig {
    /// Checks every setting; `state_dim` is the robot's, which `end_beyond.index` must be below.
    pub fn validate(&self, state_dim: usize) -> Result<()> {
        at_least_one("episodes_per_task", self.episodes_per_task)?;
        duration_and_step("duration", self.duration, 0.02)?;
        limits::elements(
            "episodes_per_task x steps",
            &[self.episodes_per_task, limits::steps_in("duration", self.duration, 0.02)?],
        )?;
        for (i, s) in self.noise_std.iter().enumerate() {
            if !(s.is_finite() && *s >= 0.0) {
                return Err(refuse("noise_std", format!("noise_std[{i}] = {s}"), "must be finite and >= 0"));
            }
        }
        if let Some(b) = self.end_beyond {
            if b.index >= state_dim {
                return Err(refuse(
                    "end_beyond.index",
                    b.index,
                    &format!("must be below the state dimension {state_dim}"),
                ));
            }
            if !(b.limit >= 0.0) {
                return Err(refuse("end_beyond.limit", b.limit, "must be >= 0"));
            }
        }
        Ok(())
    }
}

impl VanDerPolCollection {
    /// Checks every setting.
    pub fn validate(&self) -> Result<()> {
        if self.mus.is_empty() {
            return Err(refuse("mus", "[]", "must hold at least one task"));
        }
        limits::count("mus", self.mus.len())?;
        for &mu in &self.mus {
            non_negative("mus", mu)?;
        }
        non_negative("mu_nominal", self.mu_nominal)?;
        at_least_one("trajectories", self.trajectories)?;
        let steps = duration_and_step("duration", self.duration, self.dt)?;
        limits::elements("mus x trajectories x steps", &[self.mus.len(), self.trajectories, steps])?;
        non_negative("noise_std", self.noise_std)?;
        // Noise far above the oscillator's scale makes labels (backward differences) overflow.
        if self.noise_std > 1e6 {
            return Err(refuse("noise_std", self.noise_std, "must be at most 1e6"));
        }
        Ok(())
    }
}

impl MetaTrainingConfig {
    /// Checks every setting, the MAML settings and the architecture included.
    pub fn validate(&self) -> Result<()> {
        metampc_nn::Architecture::new(&self.layer_sizes, metampc_nn::Activation::Relu)?;
        finite("inner_lr", self.inner_lr)?;
        positive("outer_lr", self.outer_lr)?;
        at_least_one("iterations", self.iterations)?;
        limits::iterations("iterations", self.iterations)?;
        at_least_one("k", self.k)?;
        Ok(self.maml().validate()?)
    }
}

impl PaperConfig {
    /// Checks every stage's settings.
    pub fn validate(&self) -> Result<()> {
        self.vdp_data.validate()?;
        self.vdp_meta.validate()?;
        self.vdp.validate()?;
        self.cartpole_data.validate(4)?;
        self.cartpole_meta.validate()?;
        self.cartpole.validate()?;
        self.quadrotor_data.validate(6)?;
        self.quadrotor_meta.validate()?;
        self.quadrotor_stabilization.validate()?;
        self.quadrotor_tracking.validate()?;
        self.quadrotor_tracking_data.validate(6)?;
        self.quadrotor_tracking_meta.validate()?;
        Ok(())
    }
}

/// Reads a `T` from `value`, refusing every key that `T` does not have, at any depth: `T` is
/// read, written back, and each key of `value` must appear in what was written (fields that
/// serde fills with defaults are there too). The error names the key's path (`controllers[1].foo`).
pub fn from_value_strict<T: Serialize + DeserializeOwned>(value: Value) -> Result<T> {
    let parsed: T = serde_json::from_value(value.clone())?;
    let written = serde_json::to_value(&parsed)?;
    if let Some(path) = unknown_key(&value, &written, String::new()) {
        return Err(ExperimentError::from(InvalidSetting::new("config", format!("unknown key `{path}`"))));
    }
    Ok(parsed)
}

/// `defaults` with the keys of `overrides` laid over them, at any depth: an object merges key
/// by key, anything else (a number, a list, `null`) replaces the value. A key the defaults do
/// not have is refused with its path (`cartpole.adaptation.epoch`), and the result is read with
/// [`from_value_strict`], so a value of the wrong type is refused too.
pub fn with_overrides<T: Serialize + DeserializeOwned>(defaults: &T, overrides: Value) -> Result<T> {
    let mut base = serde_json::to_value(defaults)?;
    overlay(&mut base, overrides, "")?;
    from_value_strict(base)
}

/// Overlays `update` onto `base`, refusing keys `base` does not have.
fn overlay(base: &mut Value, update: Value, path: &str) -> Result<()> {
    match (base, update) {
        (Value::Object(b), Value::Object(u)) => {
            for (k, v) in u {
                let here = if path.is_empty() { k.clone() } else { format!("{path}.{k}") };
                match b.get_mut(&k) {
                    Some(slot) => overlay(slot, v, &here)?,
                    None => {
                        let known: Vec<&String> = b.keys().collect();
                        return Err(ExperimentError::from(InvalidSetting::new(
                            "config",
                            format!("unknown configuration key `{here}` (known: {known:?})"),
                        )));
                    }
                }
            }
            Ok(())
        }
        (slot, v) => {
            *slot = v;
            Ok(())
        }
    }
}

/// The path of the first key of `given` that `known` lacks.
fn unknown_key(given: &Value, known: &Value, path: String) -> Option<String> {
    match (given, known) {
        (Value::Object(g), Value::Object(k)) => g.iter().find_map(|(key, v)| {
            let here = if path.is_empty() { key.clone() } else { format!("{path}.{key}") };
            match k.get(key) {
                Some(kv) => unknown_key(v, kv, here),
                None => Some(here),
            }
        }),
        (Value::Array(g), Value::Array(k)) => {
            g.iter().zip(k).enumerate().find_map(|(i, (gv, kv))| unknown_key(gv, kv, format!("{path}[{i}]")))
        }
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn strict_reading_names_nested_unknown_keys() {
        let mut v = serde_json::to_value(PaperConfig::default().cartpole).unwrap();
        assert!(from_value_strict::<RobotExperimentConfig>(v.clone()).is_ok());
        v["controllers"][1]["colour"] = Value::from("red");
        let e = from_value_strict::<RobotExperimentConfig>(v).unwrap_err().to_string();
        assert!(e.contains("controllers[1].colour"), "{e}");
    }

    #[test]
    fn overrides_replace_only_the_keys_they_give() {
        let defaults = PaperConfig::default();
        let overrides = serde_json::json!({"cartpole": {"trials": 3, "adaptation": {"epochs": 5}}, "vdp": {"k": 7}});
        let c = with_overrides(&defaults, overrides).unwrap();
        assert_eq!((c.cartpole.trials, c.cartpole.adaptation.epochs, c.vdp.k), (3, 5, 7));
        let mut expected = defaults.clone();
        (expected.cartpole.trials, expected.cartpole.adaptation.epochs, expected.vdp.k) = (3, 5, 7);
        assert_eq!(c, expected, "every other setting is the default's");
        assert_eq!(with_overrides(&defaults, serde_json::json!({})).unwrap(), defaults);
        // A list replaces the whole list; null clears an option.
        let one = serde_json::json!({"cartpole": {"controllers": [{"variant": "nominal", "every_step": false}]}});
        assert_eq!(with_overrides(&defaults, one).unwrap().cartpole.controllers.len(), 1);
        let with_noise = serde_json::json!({"cartpole": {"protocol": {"input_reference": [0.0]}}});
        let noisy = with_overrides(&defaults, with_noise).unwrap();
        assert_eq!(noisy.cartpole.protocol.input_reference, Some(vec![0.0]));
        let cleared = serde_json::json!({"cartpole": {"protocol": {"input_reference": null}}});
        assert_eq!(with_overrides(&noisy, cleared).unwrap().cartpole.protocol.input_reference, None);
    }

    #[test]
    fn overrides_refuse_unknown_keys_and_wrong_types() {
        let defaults = PaperConfig::default();
        let e = with_overrides(&defaults, serde_json::json!({"cartpole": {"adaptation": {"epoch": 5}}})).unwrap_err();
        assert!(e.to_string().contains("`cartpole.adaptation.epoch`"), "{e}");
        assert!(with_overrides(&defaults, serde_json::json!({"cartpole": {"trials": "many"}})).is_err());
        assert!(with_overrides(&defaults, serde_json::json!({"cartpole": {"trials": -1}})).is_err());
    }

    #[test]
    fn the_presets_are_valid_and_named() {
        for name in crate::paper::PRESETS {
            let c = PaperConfig::preset(name).unwrap();
            c.validate().unwrap();
            let text = serde_json::to_string(&c).unwrap();
            assert_eq!(from_value_strict::<PaperConfig>(serde_json::from_str(&text).unwrap()).unwrap(), c, "{name}");
        }
        assert!(PaperConfig::preset("acados").is_err());
        assert_ne!(PaperConfig::authors(), PaperConfig::default());
    }

    #[test]
    fn the_paper_defaults_are_valid() {
        PaperConfig::default().validate().unwrap();
    }

    #[test]
    fn ranges_are_checked() {
        let p = PaperConfig::default();
        let cases: Vec<(&str, Result<()>)> = vec![
            ("horizon_steps 0", VanDerPolConfig { horizon_steps: 0, ..p.vdp.clone() }.validate()),
            ("duration 1e308", VanDerPolConfig { duration: 1e308, ..p.vdp.clone() }.validate()),
            ("dt 1e-9", VanDerPolConfig { dt: 1e-9, ..p.vdp.clone() }.validate()),
            ("label_noise_std -1", VanDerPolConfig { label_noise_std: -1.0, ..p.vdp.clone() }.validate()),
            ("trials 0", RobotExperimentConfig { trials: 0, ..p.cartpole.clone() }.validate()),
            ("duration -1", RobotExperimentConfig { duration: -1.0, ..p.cartpole.clone() }.validate()),
            ("duration 0", RobotExperimentConfig { duration: 0.0, ..p.cartpole.clone() }.validate()),
            ("success_norm -1", RobotExperimentConfig { success_norm: -1.0, ..p.cartpole.clone() }.validate()),
            ("layer_sizes []", MetaTrainingConfig { layer_sizes: vec![], ..p.vdp_meta.clone() }.validate()),
            ("vdp data duration 1e308", VanDerPolCollection { duration: 1e308, ..p.vdp_data.clone() }.validate()),
            ("vdp data noise 1e308", VanDerPolCollection { noise_std: 1e308, ..p.vdp_data.clone() }.validate()),
            ("vdp data dt 1e-9", VanDerPolCollection { dt: 1e-9, ..p.vdp_data.clone() }.validate()),
        ];
        for (what, r) in cases {
            assert!(r.is_err(), "{what} accepted");
        }
        let mut c = p.cartpole_data.clone();
        c.end_beyond = Some(crate::dataset::StateLimit { index: 99, limit: 1.0, keep_crossing_step: false });
        assert!(c.validate(4).is_err());
        let mut r = p.cartpole.clone();
        r.mpc.qp.tolerance = 1e308;
        assert!(r.validate().is_err());
    }
}
