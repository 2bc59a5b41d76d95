//! The integration tests of this package, one module per feature, in one test binary: each
//! binary links the whole stack again and instantiates its generics again, so one binary per
//! file cost most of the release build (docs/decisions.md, "One test binary per package").

mod physics;
mod plant_api;
mod twins;
