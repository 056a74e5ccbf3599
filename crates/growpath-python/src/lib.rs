//! Python bindings of the growpath crate: the module `growpath._core`.
//! No numerics here: each function converts its arguments and calls the crate.

use pyo3::prelude::*;

mod bench;
mod convert;
mod dynamics;
mod growth;
mod inverse_kinematics;
mod planner;
mod retiming;
mod robot;
mod spline;

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    robot::register(m)?;
    dynamics::register(m)?;
    growth::register(m)?;
    spline::register(m)?;
    planner::register(m)?;
    bench::register(m)?;
    retiming::register(m)?;
    inverse_kinematics::register(m)?;
    Ok(())
}
