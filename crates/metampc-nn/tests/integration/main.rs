//! The integration tests of this package, one module per feature, in one test binary: each
//! binary links the whole stack again and instantiates its generics again, so one binary per
//! file cost most of the release build (docs/decisions.md, "One test binary per package").
//! Tests that change process-wide state (a forced SIMD path, a counting allocator over every
//! thread) or time calls stay binaries of their own next to this directory.

mod bad_input;
mod common;
mod fine_tune;
mod float32;
mod gradients;
mod io;
mod limits;
mod maml;
mod packed_weights;
mod task_split;
