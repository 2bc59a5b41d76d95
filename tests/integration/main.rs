//! The integration tests of this package, one module per feature, in one test binary: each
//! binary links the whole stack again and instantiates its generics again, so one binary per
//! file cost most of the release build (docs/decisions.md, "One test binary per package").

mod cache_keys;
mod cartpole_scaled;
mod claims;
mod common;
mod compiled_step;
mod determinism;
mod error_kinds;
mod paper_claims;
mod presets;
mod protocol;
mod recording;
mod resume;
mod soak;
