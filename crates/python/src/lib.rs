//! `nav-python`: the simulator as a Python extension module (`nav_gym._nav`, built by maturin
//! from `pyproject.toml`), under the Gymnasium environments of the `nav_gym` package.
//!
//! [`Env`] wraps one `nav_sim::NavEnv` built from the toolkit's own configuration (the embedded
//! default, an optional config file and `--set`-style overrides, through the same loader as the
//! `nav` binary), so the observation, the actions, the reward and the scenario seeds are exactly
//! those of `nav train` and `nav eval`. Observations cross as little-endian `f32` bytes, which
//! the Python side views as NumPy arrays without a copy of ours. Every error a user can cause
//! (a bad key, a bad value, a missing map file) is a Python `ValueError` naming the file and
//! the field, never a crash of the interpreter.
//!
//! PyO3 is the binding library (maintained, the standard for Rust extensions); no NumPy crate is
//! needed for bytes.

use std::path::PathBuf;

use nav_sim::{Environment, NavEnv, Subset};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};

fn value_error(e: impl std::error::Error) -> PyErr {
    PyValueError::new_err(nav_core::error_chain(&e))
}

/// One navigation environment: a scenario family (or a ROS / Moving AI map file) under the
/// toolkit's configuration.
#[pyclass(unsendable, module = "nav_gym._nav")]
pub struct Env {
    env: NavEnv,
    spec: nav_sim::ScenarioSpec,
    map_shape: (usize, usize, usize),
}

#[pymethods]
impl Env {
    /// `scenarios`: a family name (`warehouse`, `office`, `factory`, `mall`, `barn`), a family
    /// `.toml`, or a map file (`.yaml`, `.map`); `sets`: `key=value` overrides as `--set`;
    /// `config`: a TOML file overlaid on the default first, as `--config`.
    #[new]
    #[pyo3(signature = (scenarios = "warehouse", sets = Vec::new(), config = None, profile = None))]
    fn new(
        scenarios: &str,
        sets: Vec<String>,
        config: Option<PathBuf>,
        profile: Option<String>,
    ) -> PyResult<Self> {
        let cfg = nav_experiments::config::load_with_profile(
            profile.as_deref(),
            config.as_deref(),
            &sets,
        )
        .map_err(value_error)?;
        let spec = nav_experiments::runner::load_family(scenarios).map_err(value_error)?;
        let map_shape = (
            cfg.local_map.channels.len(),
            cfg.local_map.size,
            cfg.local_map.size,
        );
        let env =
            NavEnv::new(cfg.sim, spec.clone(), cfg.lidar, cfg.local_map).map_err(value_error)?;
        Ok(Env {
            env,
            spec,
            map_shape,
        })
    }

    /// The layout seeds of a split (`train`, `val`, `test`), in `nav eval`'s order.
    fn seeds(&self, split: &str) -> PyResult<Vec<u64>> {
        let subset = match split {
            "train" => Subset::Train,
            "val" => Subset::Val,
            "test" => Subset::Test,
            other => {
                return Err(PyValueError::new_err(format!(
                    "split `{other}`: expected train, val or test"
                )));
            }
        };
        Ok(self.spec.split.seeds(subset).collect())
    }

    /// Starts the episode of layout `seed` (its start, goal and initial obstacles).
    fn reset(&mut self, seed: u64) -> PyResult<()> {
        self.env.reset(seed).map_err(value_error)
    }

    /// Applies discrete action `action`: returns `(reward, terminated, truncated, info)`, with
    /// `info` holding `event` (`success`, `collision`, `timeout` or None), `d_obs` (m), the
    /// reward terms `r_dist`, `r_col`, `r_smooth`, `r_terminal`, `r_time`, and `pose`, `v`,
    /// `omega`.
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        action: usize,
    ) -> PyResult<(f64, bool, bool, Bound<'py, PyDict>)> {
        if action >= self.env.num_actions() {
            return Err(PyValueError::new_err(format!(
                "action {action} out of 0..{}",
                self.env.num_actions()
            )));
        }
        if self.env.world().is_none() {
            return Err(PyValueError::new_err("step before reset"));
        }
        let s = self.env.step(action);
        let info = PyDict::new(py);
        let event = s.info.event.map(|e| match e {
            nav_sim::Event::Success => "success",
            nav_sim::Event::Collision => "collision",
            nav_sim::Event::Timeout => "timeout",
        });
        info.set_item("event", event)?;
        info.set_item("d_obs", s.info.d_obs)?;
        info.set_item("r_dist", s.info.terms.dist)?;
        info.set_item("r_col", s.info.terms.col)?;
        info.set_item("r_smooth", s.info.terms.smooth)?;
        info.set_item("r_terminal", s.info.terms.terminal)?;
        info.set_item("r_time", s.info.terms.time)?;
        info.set_item("pose", s.info.pose.to_vec())?;
        info.set_item("v", s.info.v)?;
        info.set_item("omega", s.info.omega)?;
        Ok((s.reward, s.terminated, s.truncated, info))
    }

    /// The local map of the current observation, `C x S x S` float32 little-endian bytes.
    fn obs_map<'py>(&self, py: Python<'py>) -> Bound<'py, PyBytes> {
        let bytes: Vec<u8> = self
            .env
            .obs_map()
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        PyBytes::new(py, &bytes)
    }

    /// The low-dimensional state of the current observation, float32 little-endian bytes.
    fn obs_state<'py>(&self, py: Python<'py>) -> Bound<'py, PyBytes> {
        let bytes: Vec<u8> = self
            .env
            .obs_aux()
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        PyBytes::new(py, &bytes)
    }

    /// Number of discrete actions.
    #[getter]
    fn num_actions(&self) -> usize {
        self.env.num_actions()
    }

    /// The local map's shape `(C, S, S)`.
    #[getter]
    fn map_shape(&self) -> (usize, usize, usize) {
        self.map_shape
    }

    /// Length of the low-dimensional state.
    #[getter]
    fn state_len(&self) -> usize {
        nav_sim::AUX_LEN
    }

    /// The (v, ω) command of each action, m/s and rad/s.
    fn actions(&self) -> Vec<(f64, f64)> {
        let c = self.env.config();
        (0..c.num_actions()).map(|a| c.action(a)).collect()
    }
}

/// The extension module `nav_gym._nav`.
#[pymodule]
fn _nav(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Env>()?;
    Ok(())
}
