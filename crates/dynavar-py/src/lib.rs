//! `dynavar._core`: the Python binding of `dynavar-core`.
//!
//! It only converts: numpy arrays in, one core call with the GIL released, numpy arrays out.
//! Core errors map onto one exception hierarchy (`From<PyCoreError> for PyErr`), and a panic in
//! the core is caught at the boundary and raised as `dynavar.InternalError`, never unwinding
//! into the interpreter.

use dynavar_core::noise_id::identify;
use dynavar_core::{CoreError, DataType, Estimator, Prepared, Series, TauSpec};
use numpy::{IntoPyArray, PyArray1, PyReadonlyArray1};
use pyo3::create_exception;
use pyo3::exceptions::{PyKeyboardInterrupt, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use std::panic::{catch_unwind, AssertUnwindSafe};

create_exception!(_core, DynavarError, PyValueError, "Base class of dynavar's input errors (a ValueError).");
create_exception!(_core, InvalidArgumentError, DynavarError, "An argument has a value outside its domain.");
create_exception!(_core, NonFiniteError, DynavarError, "The data hold an infinite value.");
create_exception!(_core, TooShortError, DynavarError, "The data are too short for what was asked.");
create_exception!(_core, NoFiniteDataError, DynavarError, "The data hold no finite sample.");
create_exception!(_core, InternalError, PyRuntimeError, "A bug in dynavar's core; please report it.");

/// Newtype so that the binding can own the conversion of core errors.
pub struct PyCoreError(pub CoreError);

impl From<CoreError> for PyCoreError {
    fn from(e: CoreError) -> Self {
        PyCoreError(e)
    }
}

impl From<PyCoreError> for PyErr {
    fn from(e: PyCoreError) -> PyErr {
        let msg = e.0.to_string();
        match e.0 {
            CoreError::InvalidArgument { .. } => InvalidArgumentError::new_err(msg),
            CoreError::NonFinite { .. } => NonFiniteError::new_err(msg),
            CoreError::TooShort { .. } => TooShortError::new_err(msg),
            CoreError::NoFiniteData { .. } => NoFiniteDataError::new_err(msg),
            CoreError::Cancelled => PyKeyboardInterrupt::new_err(msg),
        }
    }
}

/// Runs a core call without the GIL and with panics caught.
fn run<T: Send>(py: Python<'_>, f: impl FnOnce() -> Result<T, CoreError> + Send) -> PyResult<T> {
    match py.detach(|| catch_unwind(AssertUnwindSafe(f))) {
        Ok(Ok(v)) => Ok(v),
        Ok(Err(e)) => Err(PyCoreError(e).into()),
        Err(payload) => {
            let what = payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".into());
            Err(InternalError::new_err(format!("internal error in dynavar's core (please report): {what}")))
        }
    }
}

fn tau_spec(kind: Option<&str>, seconds: Option<Vec<f64>>) -> Result<TauSpec, CoreError> {
    match (kind, seconds) {
        (_, Some(s)) => TauSpec::seconds(s),
        (Some(k), None) => TauSpec::parse(k),
        (None, None) => Ok(TauSpec::Octave),
    }
}

type F64Array<'py> = Bound<'py, PyArray1<f64>>;
type U64Array<'py> = Bound<'py, PyArray1<u64>>;

/// static_dev(data, rate, data_type, estimator, taus_kind=None, taus_seconds=None)
/// -> (m, taus, devs, ns)
#[pyfunction]
#[pyo3(signature = (data, rate, data_type, estimator, taus_kind=None, taus_seconds=None))]
fn static_dev<'py>(
    py: Python<'py>,
    data: PyReadonlyArray1<'py, f64>,
    rate: f64,
    data_type: &str,
    estimator: &str,
    taus_kind: Option<&str>,
    taus_seconds: Option<Vec<f64>>,
) -> PyResult<(U64Array<'py>, F64Array<'py>, F64Array<'py>, U64Array<'py>)> {
    let x = data.as_slice()?;
    let out = run(py, || {
        let dt = DataType::parse(data_type)?;
        let est = Estimator::parse(estimator)?;
        let spec = tau_spec(taus_kind, taus_seconds)?;
        let series = Series::new(x, rate, dt)?;
        dynavar_core::compute(&series, est, &spec)
    })?;
    let m: Vec<u64> = out.m.iter().map(|&v| v as u64).collect();
    Ok((m.into_pyarray(py), out.taus.into_pyarray(py), out.devs.into_pyarray(py), out.ns.into_pyarray(py)))
}

/// noise_id(data, rate, data_type, ms, dmax) -> (alpha, alpha_est, method)
#[pyfunction]
fn noise_id<'py>(
    py: Python<'py>,
    data: PyReadonlyArray1<'py, f64>,
    rate: f64,
    data_type: &str,
    ms: Vec<usize>,
    dmax: u32,
) -> PyResult<(Bound<'py, PyArray1<i64>>, F64Array<'py>, Vec<&'static str>)> {
    let x = data.as_slice()?;
    let ids = run(py, || {
        let dt = DataType::parse(data_type)?;
        let series = Series::new(x, rate, dt)?;
        for &m in &ms {
            if m == 0 || m >= series.len() {
                return Err(CoreError::InvalidArgument {
                    name: "m",
                    value: m.to_string(),
                    reason: format!("must be in 1..{}", series.len()),
                });
            }
        }
        let prep = Prepared::new(&series, true);
        Ok(identify(&prep, &ms, dmax))
    })?;
    let alpha: Vec<i64> = ids.iter().map(|i| i.alpha as i64).collect();
    let est: Vec<f64> = ids.iter().map(|i| i.alpha_est).collect();
    let method: Vec<&'static str> = ids.iter().map(|i| i.method.name()).collect();
    Ok((alpha.into_pyarray(py), est.into_pyarray(py), method))
}

/// Raises inside the panic guard; exists so the tests can show a core panic becomes
/// `InternalError` instead of aborting the interpreter.
#[pyfunction]
fn _panic_for_test(py: Python<'_>) -> PyResult<()> {
    run(py, || -> Result<(), CoreError> { panic!("deliberate panic for the test suite") })
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add_function(wrap_pyfunction!(static_dev, m)?)?;
    m.add_function(wrap_pyfunction!(noise_id, m)?)?;
    m.add_function(wrap_pyfunction!(_panic_for_test, m)?)?;
    m.add("DynavarError", py.get_type::<DynavarError>())?;
    m.add("InvalidArgumentError", py.get_type::<InvalidArgumentError>())?;
    m.add("NonFiniteError", py.get_type::<NonFiniteError>())?;
    m.add("TooShortError", py.get_type::<TooShortError>())?;
    m.add("NoFiniteDataError", py.get_type::<NoFiniteDataError>())?;
    m.add("InternalError", py.get_type::<InternalError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
