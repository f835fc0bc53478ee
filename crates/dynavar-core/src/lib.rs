//! # dynavar-core
//!
//! The compiled core of dynavar: Allan-family estimators (NIST SP 1065), the total variance,
//! noise identification, and (in later modules) the dynamic and kurtosis-adaptive estimators.
//! Pure Rust, no Python: the binding converts, calls once and converts back.
//!
//! Every estimator works on the angle series prepared by [`series::Series`], whose points are
//! kept in double-double so that differences are exact whatever the bias or drift; the three
//! kernels of [`kernels`] do all the work.

pub mod dd;
pub mod dynamic;
pub mod error;
pub mod estimator;
pub mod kernels;
pub mod moments;
pub mod noise_id;
pub mod pyramid;
pub mod running;
pub mod schedule;
pub mod series;
pub mod simulate;
pub mod taus;
mod testutil;

pub use error::{CoreError, Result};
pub use estimator::{compute, compute_data, Estimator, Prepared, StaticOutput};
pub use series::{DataType, Series};
pub use taus::TauSpec;
