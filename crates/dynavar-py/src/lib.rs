//! `dynavar._core`: the Python binding of `dynavar-core`.
//!
//! It only converts: numpy arrays in, one core call with the GIL released, numpy arrays out.
//! Core errors map onto one exception hierarchy (`From<PyCoreError> for PyErr`), and a panic in
//! the core is caught at the boundary and raised as `dynavar.InternalError`, never unwinding
//! into the interpreter.

use dynavar_core::dynamic::{evaluate_data, evaluate_direct, DynamicOutput};
use dynavar_core::noise_id::identify_data;
use dynavar_core::schedule::{AdaptiveOptions, Params, Schedule, Threshold, Window};
use dynavar_core::stream::{DynamicStream, Rule as StreamRule};
use dynavar_core::{Control, CoreError, DataType, Estimator, TauSpec};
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
create_exception!(_core, TooLargeError, DynavarError, "The result or a working array would exceed the memory limit (dynavar.set_memory_limit).");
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
            CoreError::TooLarge { .. } => TooLargeError::new_err(msg),
        }
    }
}

/// Runs a core call without the GIL and with panics caught.
fn run<T: Send>(py: Python<'_>, f: impl FnOnce() -> Result<T, CoreError> + Send) -> PyResult<T> {
    panic_to_py(py.detach(|| catch_unwind(AssertUnwindSafe(f))))
}

/// Runs a long core call on a worker thread while the calling thread, without the GIL between
/// looks, waits for it: every 50 ms it checks for Ctrl-C (and any other pending signal) and, at
/// most every 0.25 s, calls `progress(done, total)` with the core's counts (once more with
/// `done == total` at the end). A signal or an exception from `progress` cancels the core's
/// [`Control`]; the work stops at its next check (a few milliseconds of work apart) and the
/// exception is raised. Panics are caught as in [`run`].
///
/// A call whose work is `small` (well under a tenth of a second) runs on the calling thread
/// instead, without the GIL: starting a thread would cost more than the call.
fn run_ctl<T: Send>(py: Python<'_>, small: bool, progress: Option<&Bound<'_, PyAny>>, f: impl FnOnce(&Control) -> Result<T, CoreError> + Send) -> PyResult<T> {
    use std::time::{Duration, Instant};
    let ctl = Control::new();
    if small {
        let v = panic_to_py(py.detach(|| catch_unwind(AssertUnwindSafe(|| f(&ctl)))))?;
        if let Some(cb) = progress {
            let (_, total) = ctl.progress();
            cb.call1((total, total))?;
        }
        return Ok(v);
    }
    let mut raised: Option<PyErr> = None;
    // the worker's "finished" flag, and the condition the calling thread waits on
    let finished = (std::sync::Mutex::new(false), std::sync::Condvar::new());
    let outcome = std::thread::scope(|s| {
        let worker = s.spawn(|| {
            let r = catch_unwind(AssertUnwindSafe(|| f(&ctl)));
            *finished.0.lock().unwrap_or_else(|p| p.into_inner()) = true;
            finished.1.notify_all();
            r
        });
        let mut ticked = Instant::now();
        loop {
            let done = py.detach(|| {
                let g = finished.0.lock().unwrap_or_else(|p| p.into_inner());
                let (g, _) = finished.1.wait_timeout_while(g, Duration::from_millis(50), |f| !*f).unwrap_or_else(|p| p.into_inner());
                *g
            });
            if done {
                break;
            }
            if raised.is_some() {
                continue;
            }
            let looked = py.check_signals().and_then(|_| match progress {
                Some(cb) if ticked.elapsed() >= Duration::from_millis(250) => {
                    ticked = Instant::now();
                    cb.call1(ctl.progress()).map(|_| ())
                }
                _ => Ok(()),
            });
            if let Err(e) = looked {
                raised = Some(e);
                ctl.cancel();
            }
        }
        worker.join()
    });
    if let Some(e) = raised {
        return Err(e);
    }
    let out = match outcome {
        Ok(r) => r,
        Err(payload) => Err(payload),
    };
    let v = panic_to_py(out)?;
    if let Some(cb) = progress {
        let (_, total) = ctl.progress();
        cb.call1((total, total))?;
    }
    Ok(v)
}

fn panic_to_py<T>(r: std::thread::Result<Result<T, CoreError>>) -> PyResult<T> {
    match r {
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

/// static_dev(data, rate, data_type, estimator, taus_kind=None, taus_seconds=None, progress=None)
/// -> (m, taus, devs, ns, dropped m)
#[pyfunction]
#[pyo3(signature = (data, rate, data_type, estimator, taus_kind=None, taus_seconds=None, progress=None))]
#[allow(clippy::too_many_arguments, clippy::type_complexity)]
fn static_dev<'py>(
    py: Python<'py>,
    data: PyReadonlyArray1<'py, f64>,
    rate: f64,
    data_type: &str,
    estimator: &str,
    taus_kind: Option<&str>,
    taus_seconds: Option<Vec<f64>>,
    progress: Option<Bound<'py, PyAny>>,
) -> PyResult<(U64Array<'py>, F64Array<'py>, F64Array<'py>, U64Array<'py>, U64Array<'py>)> {
    let x = data.as_slice()?;
    // a short record on a sparse grid is a matter of microseconds
    let small = x.len() <= 1 << 16 && (taus_kind != Some("all") || x.len() <= 1 << 11) && taus_seconds.as_ref().is_none_or(|t| t.len() <= 64);
    let out = run_ctl(py, small, progress.as_ref(), |ctl| {
        let dt = DataType::parse(data_type)?;
        let est = Estimator::parse(estimator)?;
        let spec = tau_spec(taus_kind, taus_seconds)?;
        dynavar_core::compute_data(x, rate, dt, est, &spec, ctl)
    })?;
    let as_u64 = |v: &[usize]| v.iter().map(|&v| v as u64).collect::<Vec<u64>>();
    let (m, dropped) = (as_u64(&out.m), as_u64(&out.dropped));
    Ok((m.into_pyarray(py), out.taus.into_pyarray(py), out.devs.into_pyarray(py), out.ns.into_pyarray(py), dropped.into_pyarray(py)))
}

/// set_memory_limit(bytes): the largest single allocation the core makes on a caller's behalf.
#[pyfunction]
fn set_memory_limit(bytes: u64) {
    dynavar_core::alloc::set_max_bytes(bytes);
}

/// memory_limit() -> bytes
#[pyfunction]
fn memory_limit() -> u64 {
    dynavar_core::alloc::max_bytes()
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
) -> PyResult<(I64Array<'py>, F64Array<'py>, Vec<&'static str>)> {
    let x = data.as_slice()?;
    let small = x.len() <= 1 << 16 && ms.len() <= 64;
    let ids = run_ctl(py, small, None, |ctl| {
        let dt = DataType::parse(data_type)?;
        let tau0 = dynavar_core::series::check_rate(rate)?;
        let scan = dynavar_core::series::scan_mean(x)?;
        // the classes are blind to the scale; the sums of squares behind them are not
        let (x, _) = dynavar_core::series::normalised(x, scan);
        let points = if dt == DataType::Rate { x.len() + 1 } else { x.len() };
        for &m in &ms {
            if m == 0 || m >= points {
                return Err(CoreError::InvalidArgument { name: "m", value: m.to_string(), reason: format!("must be in 1..{points}") });
            }
        }
        let _ = tau0;
        identify_data(&x, rate, dt, &ms, dmax, ctl)
    })?;
    let alpha: Vec<i64> = ids.iter().map(|i| i.alpha as i64).collect();
    let est: Vec<f64> = ids.iter().map(|i| i.alpha_est).collect();
    let method: Vec<&'static str> = ids.iter().map(|i| i.method.name()).collect();
    Ok((alpha.into_pyarray(py), est.into_pyarray(py), method))
}

type I64Array<'py> = Bound<'py, PyArray1<i64>>;

/// The windows' starts and lengths as int64 arrays.
fn windows_out<'py>(py: Python<'py>, w: &[Window]) -> (I64Array<'py>, I64Array<'py>) {
    let start: Vec<i64> = w.iter().map(|w| w.start as i64).collect();
    let len: Vec<i64> = w.iter().map(|w| w.len as i64).collect();
    (start.into_pyarray(py), len.into_pyarray(py))
}

/// The windows of a dynamic estimator, held in the core: `Schedule.fixed`, `.kurtosis_adaptive`
/// and `.custom` make one (defaults resolved and checked by the core), `evaluate` runs the
/// engine on its windows (the taus resolved in the same call).
#[pyclass(name = "Schedule", module = "dynavar._core", frozen)]
struct PySchedule {
    inner: Schedule,
}

fn parse_taus(taus_kind: Option<&str>, taus_seconds: Option<Vec<f64>>) -> Result<Option<TauSpec>, CoreError> {
    match (taus_kind, taus_seconds) {
        (None, None) => Ok(None),
        (k, s) => tau_spec(k, s).map(Some),
    }
}

#[pymethods]
impl PySchedule {
    /// fixed(n, window=None, hop=None): DAVAR's windows over n input samples
    #[staticmethod]
    #[pyo3(signature = (n, window=None, hop=None))]
    fn fixed(py: Python<'_>, n: usize, window: Option<usize>, hop: Option<usize>) -> PyResult<Self> {
        Ok(PySchedule { inner: run(py, || Schedule::fixed(n, window, hop))? })
    }

    /// kurtosis_adaptive(data, data_type, min_window=None, max_window=None, window_step=None,
    /// threshold=None (auto), reference_span=None, initial_window=None, hop=None)
    #[staticmethod]
    #[pyo3(signature = (data, data_type, min_window=None, max_window=None, window_step=None, threshold=None, reference_span=None, initial_window=None, hop=None))]
    #[allow(clippy::too_many_arguments)]
    fn kurtosis_adaptive(
        py: Python<'_>,
        data: PyReadonlyArray1<'_, f64>,
        data_type: &str,
        min_window: Option<usize>,
        max_window: Option<usize>,
        window_step: Option<f64>,
        threshold: Option<f64>,
        reference_span: Option<(usize, usize)>,
        initial_window: Option<usize>,
        hop: Option<usize>,
    ) -> PyResult<Self> {
        let x = data.as_slice()?;
        let threshold = match threshold {
            Some(k) => Threshold::Value(k),
            None => Threshold::Auto(reference_span),
        };
        let opts = AdaptiveOptions { min_window, max_window, window_step, threshold, initial_window, hop };
        let inner = run(py, || Schedule::kurtosis_adaptive(x, DataType::parse(data_type)?, &opts))?;
        Ok(PySchedule { inner })
    }

    /// custom(n, start, length): windows given one by one
    #[staticmethod]
    fn custom(py: Python<'_>, n: usize, start: PyReadonlyArray1<'_, i64>, length: PyReadonlyArray1<'_, i64>) -> PyResult<Self> {
        let (s, l) = (start.as_slice()?, length.as_slice()?);
        Ok(PySchedule { inner: run(py, || Schedule::custom(n, windows_of(s, l)?))? })
    }

    /// input samples the schedule covers
    #[getter]
    fn n(&self) -> usize {
        self.inner.n
    }

    /// (start, length) of every window, int64
    fn windows<'py>(&self, py: Python<'py>) -> (I64Array<'py>, I64Array<'py>) {
        windows_out(py, &self.inner.windows)
    }

    /// the rule's kurtosis of every window (None for a fixed or custom schedule)
    fn rule_kurtosis<'py>(&self, py: Python<'py>) -> Option<F64Array<'py>> {
        self.inner.kurtosis.as_ref().map(|k| k.clone().into_pyarray(py))
    }

    /// window_kurtosis(data, data_type): the kurtosis of every window of the data
    fn window_kurtosis<'py>(&self, py: Python<'py>, data: PyReadonlyArray1<'py, f64>, data_type: &str) -> PyResult<F64Array<'py>> {
        let x = data.as_slice()?;
        let k = run(py, || self.inner.window_kurtosis(x, DataType::parse(data_type)?))?;
        Ok(k.into_pyarray(py))
    }

    /// the parameters as used: [(name, value)], value an int or a float
    fn params(&self, py: Python<'_>) -> PyResult<Vec<(&'static str, Py<PyAny>)>> {
        params_of(py, self.inner.params, true)
    }

    /// the method: "davar", "kdtvar" or "custom"
    #[getter]
    fn method(&self) -> &'static str {
        match self.inner.params {
            Params::Fixed { .. } => "davar",
            Params::Adaptive(_) => "kdtvar",
            Params::Custom => "custom",
        }
    }

    /// the longest window the schedule may hold
    #[getter]
    fn max_window(&self) -> usize {
        self.inner.max_window()
    }

    /// factors(estimator, data_type, rate, taus_kind=None, taus_seconds=None) -> m
    #[pyo3(signature = (estimator, data_type, rate, taus_kind=None, taus_seconds=None))]
    fn factors<'py>(&self, py: Python<'py>, estimator: &str, data_type: &str, rate: f64, taus_kind: Option<&str>, taus_seconds: Option<Vec<f64>>) -> PyResult<U64Array<'py>> {
        let ms = run(py, || {
            let spec = parse_taus(taus_kind, taus_seconds)?;
            self.inner.factors(Estimator::parse(estimator)?, DataType::parse(data_type)?, rate, spec.as_ref())
        })?;
        Ok(ms.into_iter().map(|m| m as u64).collect::<Vec<_>>().into_pyarray(py))
    }

    /// evaluate(data, rate, data_type, estimator, taus_kind=None, taus_seconds=None,
    /// progress=None) -> (m, taus, devs (E*T, row-major), ns)
    #[pyo3(signature = (data, rate, data_type, estimator, taus_kind=None, taus_seconds=None, progress=None))]
    #[allow(clippy::too_many_arguments, clippy::type_complexity)]
    fn evaluate<'py>(
        &self,
        py: Python<'py>,
        data: PyReadonlyArray1<'py, f64>,
        rate: f64,
        data_type: &str,
        estimator: &str,
        taus_kind: Option<&str>,
        taus_seconds: Option<Vec<f64>>,
        progress: Option<Bound<'py, PyAny>>,
    ) -> PyResult<(U64Array<'py>, F64Array<'py>, F64Array<'py>, I64Array<'py>)> {
        let x = data.as_slice()?;
        // a few windows of a short record are a matter of microseconds
        let small = x.len() <= 1 << 14 && self.inner.windows.len() * 16 <= 1 << 14;
        let inner = &self.inner;
        let out = run_ctl(py, small, progress.as_ref(), |ctl| {
            let spec = parse_taus(taus_kind, taus_seconds)?;
            inner.evaluate(x, rate, DataType::parse(data_type)?, Estimator::parse(estimator)?, spec.as_ref(), ctl)
        })?;
        let m: Vec<u64> = out.m.iter().map(|&m| m as u64).collect();
        let (t, d, n) = surface(py, out);
        Ok((m.into_pyarray(py), t, d, n))
    }

    fn __len__(&self) -> usize {
        self.inner.windows.len()
    }
}

/// A dynamic estimator on a stream of samples (DAVAR's fixed windows or K-DTVAR's rule), held
/// in the core: `push` appends a chunk and returns the epochs it completed.
#[pyclass(name = "Stream", module = "dynavar._core")]
struct PyStream {
    inner: DynamicStream,
}

type StreamOut<'py> = (I64Array<'py>, I64Array<'py>, F64Array<'py>, F64Array<'py>, I64Array<'py>);

fn emitted_out(py: Python<'_>, e: dynavar_core::stream::Emitted) -> StreamOut<'_> {
    let (start, len) = windows_out(py, &e.windows);
    let (_, devs, ns) = surface(py, e.out);
    (start, len, e.kurtosis.into_pyarray(py), devs, ns)
}

#[pymethods]
impl PyStream {
    /// fixed(rate, data_type, estimator, window, hop=None, calibration=None, taus_kind=None,
    /// taus_seconds=None)
    #[staticmethod]
    #[pyo3(signature = (rate, data_type, estimator, window, hop=None, calibration=None, taus_kind=None, taus_seconds=None))]
    #[allow(clippy::too_many_arguments)]
    fn fixed(py: Python<'_>, rate: f64, data_type: &str, estimator: &str, window: usize, hop: Option<usize>, calibration: Option<usize>, taus_kind: Option<&str>, taus_seconds: Option<Vec<f64>>) -> PyResult<Self> {
        let inner = run(py, || {
            let spec = parse_taus(taus_kind, taus_seconds)?;
            DynamicStream::fixed(rate, DataType::parse(data_type)?, Estimator::parse(estimator)?, window, hop, calibration, spec.as_ref())
        })?;
        Ok(PyStream { inner })
    }

    /// adaptive(rate, data_type, estimator, min_window, max_window, window_step=None,
    /// threshold=None (auto), initial_window=None, hop=None, calibration=None, taus_kind=None,
    /// taus_seconds=None)
    #[staticmethod]
    #[pyo3(signature = (rate, data_type, estimator, min_window, max_window, window_step=None, threshold=None, initial_window=None, hop=None, calibration=None, taus_kind=None, taus_seconds=None))]
    #[allow(clippy::too_many_arguments)]
    fn adaptive(
        py: Python<'_>,
        rate: f64,
        data_type: &str,
        estimator: &str,
        min_window: usize,
        max_window: usize,
        window_step: Option<f64>,
        threshold: Option<f64>,
        initial_window: Option<usize>,
        hop: Option<usize>,
        calibration: Option<usize>,
        taus_kind: Option<&str>,
        taus_seconds: Option<Vec<f64>>,
    ) -> PyResult<Self> {
        let threshold = threshold.map_or(Threshold::Auto(None), Threshold::Value);
        let opts = AdaptiveOptions { min_window: Some(min_window), max_window: Some(max_window), window_step, threshold, initial_window, hop };
        let inner = run(py, || {
            let spec = parse_taus(taus_kind, taus_seconds)?;
            DynamicStream::adaptive(rate, DataType::parse(data_type)?, Estimator::parse(estimator)?, &opts, calibration, spec.as_ref())
        })?;
        Ok(PyStream { inner })
    }

    /// push(chunk) -> (start, length, kurtosis, devs (E*T, row-major), ns) of the epochs the
    /// chunk completed
    fn push<'py>(&mut self, py: Python<'py>, chunk: PyReadonlyArray1<'py, f64>) -> PyResult<StreamOut<'py>> {
        let x = chunk.as_slice()?;
        let inner = &mut self.inner;
        let e = run(py, || inner.push(x, Control::none()))?;
        Ok(emitted_out(py, e))
    }

    /// the averaging factors every epoch is evaluated at
    fn factors<'py>(&self, py: Python<'py>) -> U64Array<'py> {
        self.inner.factors().iter().map(|&m| m as u64).collect::<Vec<_>>().into_pyarray(py)
    }

    /// input samples pushed so far
    #[getter]
    fn samples(&self) -> usize {
        self.inner.samples()
    }

    /// samples held now (the working set)
    #[getter]
    fn buffered(&self) -> usize {
        self.inner.buffered()
    }

    /// epochs emitted so far
    #[getter]
    fn epochs(&self) -> usize {
        self.inner.epochs()
    }

    /// the K-DTVAR threshold once known (None before the calibration span has arrived, and for
    /// DAVAR)
    #[getter]
    fn threshold(&self) -> Option<f64> {
        self.inner.threshold()
    }

    #[getter]
    fn rate(&self) -> f64 {
        self.inner.rate()
    }

    #[getter]
    fn data_type(&self) -> &'static str {
        if self.inner.data_type() == DataType::Angle { "phase" } else { "freq" }
    }

    #[getter]
    fn estimator(&self) -> &'static str {
        self.inner.estimator().name()
    }

    /// "davar" or "kdtvar"
    #[getter]
    fn method(&self) -> &'static str {
        match self.inner.rule() {
            StreamRule::Fixed { .. } => "davar",
            StreamRule::Adaptive { .. } => "kdtvar",
        }
    }

    /// rate samples of the calibration span (held before the first epoch)
    #[getter]
    fn calibration(&self) -> usize {
        self.inner.span()
    }

    /// the input samples of the calibration span, from the push that completed it until the
    /// next push (None otherwise)
    fn calibration_samples<'py>(&self, py: Python<'py>) -> Option<F64Array<'py>> {
        self.inner.calibration_samples().map(|x| x.to_vec().into_pyarray(py))
    }

    /// close() -> what push returns: the epochs of a record that ended before its calibration
    /// span, else nothing new
    fn close<'py>(&mut self, py: Python<'py>) -> PyResult<StreamOut<'py>> {
        let inner = &mut self.inner;
        let e = run(py, || inner.close(Control::none()))?;
        Ok(emitted_out(py, e))
    }

    /// the parameters as used: [(name, value)]
    fn params(&self, py: Python<'_>) -> PyResult<Vec<(&'static str, Py<PyAny>)>> {
        params_of(py, self.inner.params(), self.inner.threshold().is_some())
    }

    /// the state as bytes (versioned, checksummed)
    fn state<'py>(&self, py: Python<'py>) -> Bound<'py, pyo3::types::PyBytes> {
        pyo3::types::PyBytes::new(py, &self.inner.state())
    }

    /// restore(state) -> Stream
    #[staticmethod]
    fn restore(py: Python<'_>, state: &[u8]) -> PyResult<Self> {
        Ok(PyStream { inner: run(py, || DynamicStream::restore(state))? })
    }
}

fn params_of(py: Python<'_>, p: Params, with_threshold: bool) -> PyResult<Vec<(&'static str, Py<PyAny>)>> {
    let int = |v: usize| -> PyResult<Py<PyAny>> { Ok(v.into_pyobject(py)?.into_any().unbind()) };
    let float = |v: f64| -> PyResult<Py<PyAny>> { Ok(v.into_pyobject(py)?.into_any().unbind()) };
    Ok(match p {
        Params::Fixed { window, hop } => vec![("window", int(window)?), ("hop", int(hop)?)],
        Params::Adaptive(p) => {
            let mut v = vec![
                ("hop", int(p.hop)?),
                ("min_window", int(p.min_window)?),
                ("max_window", int(p.max_window)?),
                ("window_step", float(p.window_step)?),
            ];
            if with_threshold {
                v.push(("threshold", float(p.threshold)?));
            }
            v.push(("initial_window", int(p.initial_window)?));
            v
        }
        Params::Custom => vec![],
    })
}

/// default_windows(n) -> (min_window, max_window): the core's default window lengths
#[pyfunction]
fn default_windows(n: usize) -> (usize, usize) {
    dynavar_core::schedule::default_windows(n)
}

/// max_m(estimator, n_points) -> int
#[pyfunction]
fn max_m(py: Python<'_>, estimator: &str, n_points: usize) -> PyResult<usize> {
    run(py, || Ok(Estimator::parse(estimator)?.max_m(n_points)))
}

/// estimators() -> [(name, long_name, order, overlapping, modified, total, scaled_by_tau)]: the
/// core's table of estimators, from which the Python package takes its own
#[pyfunction]
fn estimators() -> Vec<(&'static str, &'static str, u32, bool, bool, bool, bool)> {
    dynavar_core::estimator::SPECS
        .iter()
        .map(|s| (s.name, s.long_name, s.family.order, s.family.overlapping, s.family.modified, s.family.total, s.family.scaled_by_tau))
        .collect()
}

/// terms(estimator, n_points, m) -> int: the number of terms the estimator averages at factor m
#[pyfunction]
fn terms(py: Python<'_>, estimator: &str, n_points: usize, m: usize) -> PyResult<usize> {
    run(py, || Ok(Estimator::parse(estimator)?.terms(n_points, m)))
}

fn windows_of(start: &[i64], length: &[i64]) -> Result<Vec<Window>, CoreError> {
    if start.len() != length.len() {
        return Err(CoreError::InvalidArgument { name: "length", value: length.len().to_string(), reason: format!("must have as many entries as start ({})", start.len()) });
    }
    start
        .iter()
        .zip(length)
        .map(|(&s, &l)| {
            if s < 0 || l <= 0 {
                Err(CoreError::InvalidArgument { name: "window", value: format!("({s}, {l})"), reason: "start must be >= 0 and length > 0".into() })
            } else {
                Ok(Window { start: s as usize, len: l as usize })
            }
        })
        .collect()
}

/// The surface as numpy arrays; the counts as int64 (the package's integer type), converted in
/// place (same size and alignment, so the allocation is reused).
fn surface<'py>(py: Python<'py>, out: DynamicOutput) -> (F64Array<'py>, F64Array<'py>, I64Array<'py>) {
    let ns: Vec<i64> = out.ns.into_iter().map(|v| i64::try_from(v).unwrap_or(i64::MAX)).collect();
    (out.taus.into_pyarray(py), out.devs.into_pyarray(py), ns.into_pyarray(py))
}

/// dynamic_eval(data, rate, data_type, estimator, start, length, ms, progress=None, direct=False)
/// -> (taus, devs (E*T, row-major), ns)
#[pyfunction]
#[pyo3(signature = (data, rate, data_type, estimator, start, length, ms, progress=None, direct=false))]
#[allow(clippy::too_many_arguments)]
fn dynamic_eval<'py>(
    py: Python<'py>,
    data: PyReadonlyArray1<'py, f64>,
    rate: f64,
    data_type: &str,
    estimator: &str,
    start: PyReadonlyArray1<'py, i64>,
    length: PyReadonlyArray1<'py, i64>,
    ms: Vec<usize>,
    progress: Option<Bound<'py, PyAny>>,
    direct: bool,
) -> PyResult<(F64Array<'py>, F64Array<'py>, I64Array<'py>)> {
    let x = data.as_slice()?;
    let (st, ln) = (start.as_slice()?, length.as_slice()?);
    // a few windows of a short record are a matter of microseconds
    let small = x.len() <= 1 << 14 && st.len() * ms.len() <= 1 << 14;
    let out = run_ctl(py, small, progress.as_ref(), |ctl| {
        let dt = DataType::parse(data_type)?;
        let est = Estimator::parse(estimator)?;
        let windows = windows_of(st, ln)?;
        if direct {
            return evaluate_direct(x, rate, dt, est, &ms, &windows);
        }
        evaluate_data(x, rate, dt, est, &ms, &windows, ctl)
    })?;
    Ok(surface(py, out))
}

/// simulate(kind, n, std, seed, tc=0.0, tau0=1.0) -> samples
/// kind: "white", "random_walk", "flicker", "markov"
#[pyfunction]
#[pyo3(signature = (kind, n, std, seed, tc=0.0, tau0=1.0))]
fn simulate<'py>(py: Python<'py>, kind: &str, n: usize, std: f64, seed: u64, tc: f64, tau0: f64) -> PyResult<F64Array<'py>> {
    use dynavar_core::simulate as sim;
    let v = run(py, || {
        if !std.is_finite() || std < 0.0 {
            return Err(CoreError::InvalidArgument { name: "std", value: std.to_string(), reason: "must be finite and >= 0".into() });
        }
        Ok(match kind {
            "white" => sim::white(n, std, seed),
            "random_walk" => sim::random_walk(n, std, seed),
            "flicker" => sim::flicker(n, std, seed),
            "markov" => {
                if !(tc > 0.0 && tc.is_finite()) || !(tau0 > 0.0 && tau0.is_finite()) {
                    return Err(CoreError::InvalidArgument { name: "tc", value: tc.to_string(), reason: "correlation time and tau0 must be finite and > 0".into() });
                }
                sim::markov(n, std, tc, tau0, seed)
            }
            other => return Err(CoreError::InvalidArgument { name: "kind", value: format!("{other:?}"), reason: "is not one of 'white', 'random_walk', 'flicker', 'markov'".into() }),
        })
    })?;
    Ok(v.into_pyarray(py))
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
    m.add_function(wrap_pyfunction!(max_m, m)?)?;
    m.add_function(wrap_pyfunction!(default_windows, m)?)?;
    m.add_function(wrap_pyfunction!(terms, m)?)?;
    m.add_function(wrap_pyfunction!(estimators, m)?)?;
    m.add_function(wrap_pyfunction!(dynamic_eval, m)?)?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_class::<PySchedule>()?;
    m.add_class::<PyStream>()?;
    m.add_function(wrap_pyfunction!(set_memory_limit, m)?)?;
    m.add_function(wrap_pyfunction!(memory_limit, m)?)?;
    m.add("TooLargeError", py.get_type::<TooLargeError>())?;
    m.add("DynavarError", py.get_type::<DynavarError>())?;
    m.add("InvalidArgumentError", py.get_type::<InvalidArgumentError>())?;
    m.add("NonFiniteError", py.get_type::<NonFiniteError>())?;
    m.add("TooShortError", py.get_type::<TooShortError>())?;
    m.add("NoFiniteDataError", py.get_type::<NoFiniteDataError>())?;
    m.add("InternalError", py.get_type::<InternalError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
