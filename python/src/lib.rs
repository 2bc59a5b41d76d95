//! The extension module `metampc._metampc`: conversion between Python and the Rust crates, and
//! nothing else. Every call that does real work releases the GIL; every Rust error becomes an
//! exception of the tree rooted at `metampc.MetampcError`.

#[macro_use]
mod stub;
#[macro_use]
mod mirror;
#[macro_use]
mod value;

mod adapt;
mod compiled;
mod convert;
mod errors;
mod experiments;
mod external;
mod models;
mod mpc;
mod nn;
mod progress;
mod record;
mod sim;

use pyo3::prelude::*;

#[pymodule]
fn _metampc(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    errors::register(m)?;
    nn::register(m)?;
    models::register(m)?;
    compiled::register(m)?;
    record::register(m)?;
    mpc::register(m)?;
    sim::register(m)?;
    adapt::register(m)?;
    experiments::register(m)?;
    external::register_backends()?;
    Ok(())
}
