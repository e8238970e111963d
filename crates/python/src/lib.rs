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

/// An episode end's name in `info["event"]`.
fn event_name(e: nav_sim::Event) -> &'static str {
    match e {
        nav_sim::Event::Success => "success",
        nav_sim::Event::Collision => "collision",
        nav_sim::Event::Timeout => "timeout",
    }
}

/// The configuration (`nav`'s layered loader) and the scenario family, as the binary loads them.
fn load(
    scenarios: &str,
    sets: &[String],
    config: Option<&std::path::Path>,
    profile: Option<&str>,
) -> PyResult<(nav_experiments::config::Config, nav_sim::ScenarioSpec)> {
    let cfg =
        nav_experiments::config::load_with_profile(profile, config, sets).map_err(value_error)?;
    let spec = nav_experiments::runner::load_family(scenarios).map_err(value_error)?;
    Ok((cfg, spec))
}

/// `step`'s result: `(reward, terminated, truncated, info)`.
fn step_result<'py>(
    py: Python<'py>,
    s: &nav_sim::Step,
) -> PyResult<(f64, bool, bool, Bound<'py, PyDict>)> {
    let info = PyDict::new(py);
    let event = s.info.event.map(event_name);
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
    info.set_item("command", vec![s.info.command.0, s.info.command.1])?;
    info.set_item("at_fault", s.info.contact.map(|c| c.at_fault))?;
    Ok((s.reward, s.terminated, s.truncated, info))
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
        let (cfg, spec) = load(scenarios, &sets, config.as_deref(), profile.as_deref())?;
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
    /// reward terms `r_dist`, `r_col`, `r_smooth`, `r_terminal`, `r_time`, `pose`, `v`,
    /// `omega`, and on a collision `at_fault` (nuPlan's rule, docs/metrics.md; None
    /// otherwise).
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        action: usize,
    ) -> PyResult<(f64, bool, bool, Bound<'py, PyDict>)> {
        let s = self.env.try_step(action).map_err(value_error)?;
        step_result(py, &s)
    }

    /// Applies the continuous command (v, ω) (m/s, rad/s; clamped to the robot's limits) for
    /// one control period, as `nav eval` steps a planner that emits commands: returns what
    /// `step` returns.
    fn step_command<'py>(
        &mut self,
        py: Python<'py>,
        v: f64,
        w: f64,
    ) -> PyResult<(f64, bool, bool, Bound<'py, PyDict>)> {
        let s = self.env.try_step_command(v, w).map_err(value_error)?;
        step_result(py, &s)
    }

    /// The last lidar scan: `(ranges, angle_min, angle_increment, range_max)`, radians and
    /// metres in the robot frame; a beam with no return holds `range_max`.
    fn scan(&self) -> (Vec<f32>, f32, f32, f32) {
        let s = self.env.scan();
        (
            s.ranges.clone(),
            s.geometry.angle_min(),
            s.geometry.angle_increment(),
            s.geometry.range_max,
        )
    }

    /// The robot's odometry `(x, y, theta, v, omega)` (metres, radians, m/s, rad/s), world
    /// frame; None before the first reset.
    fn robot(&self) -> Option<(f64, f64, f64, f64, f64)> {
        Environment::robot(&self.env).map(|r| (r.pose[0], r.pose[1], r.pose[2], r.v, r.omega))
    }

    /// The current episode's goal `(x, y)`, metres; None before the first reset.
    fn goal(&self) -> Option<(f64, f64)> {
        self.env.scenario().map(|s| (s.goal[0], s.goal[1]))
    }

    /// The success radius of the current episode, metres.
    fn goal_radius(&self) -> f64 {
        self.env
            .scenario()
            .and_then(|s| s.goal_radius)
            .unwrap_or(self.env.config().episode.goal_radius)
    }

    /// The static layout the planners plan on, rasterised at the planning resolution:
    /// `(width, height, resolution, cells)` with `cells` one byte a cell (1 blocked, 0 free),
    /// row-major from the bottom row, origin at (0, 0): what a map server would publish.
    fn static_map<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(usize, usize, f64, Bound<'py, PyBytes>)> {
        let sc = self
            .env
            .scenario()
            .ok_or_else(|| PyValueError::new_err("static_map() before reset()"))?;
        let g = sc.layout.rasterise(nav_sim::scenario::PLAN_RES);
        let cells: Vec<u8> = g
            .cells()
            .iter()
            .map(|c| u8::from(*c != nav_grid::Cell::Free))
            .collect();
        Ok((
            g.width(),
            g.height(),
            g.resolution(),
            PyBytes::new(py, &cells),
        ))
    }

    /// The moving obstacles now (what a bag's markers show; a policy never sees them):
    /// `(people, vehicles)`, people as `(x, y, radius)`, vehicles as `(x, y, heading,
    /// length, width)`, metres and radians.
    #[allow(clippy::type_complexity)]
    fn movers(&self) -> (Vec<(f64, f64, f64)>, Vec<(f64, f64, f64, f64, f64)>) {
        let Some(w) = self.env.world() else {
            return (Vec::new(), Vec::new());
        };
        (
            w.pedestrians
                .iter()
                .map(|p| (p.pos[0], p.pos[1], p.radius))
                .collect(),
            w.vehicles
                .iter()
                .map(|v| {
                    let s = &v.shape;
                    (s.c[0], s.c[1], s.theta, 2.0 * s.half[0], 2.0 * s.half[1])
                })
                .collect(),
        )
    }

    /// Simulated time since the reset, seconds.
    fn time(&self) -> f64 {
        self.env.time()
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

    /// The scene now, top-down at `ppm` pixels per metre ([`nav_sim::raster::draw`], the
    /// picture of `nav scenario render`, with the robot at its current pose): `(height, width,
    /// rgb bytes)`, rows from the top.
    fn render_rgb<'py>(
        &self,
        py: Python<'py>,
        ppm: f64,
    ) -> PyResult<(u32, u32, Bound<'py, PyBytes>)> {
        if !(ppm.is_finite() && ppm > 0.0 && ppm <= 200.0) {
            return Err(PyValueError::new_err(format!(
                "pixels per metre {ppm}: expected a number in (0, 200]"
            )));
        }
        let (Some(sc), Some(w), Some(r)) =
            (self.env.scenario(), self.env.world(), self.env.robot())
        else {
            return Err(PyValueError::new_err(
                "render before reset: call reset() first",
            ));
        };
        let img = nav_sim::raster::draw(sc, w, Some(r.pose), self.env.config().robot.radius, ppm);
        Ok((img.height, img.width, PyBytes::new(py, &img.rgb)))
    }

    /// Control period, seconds.
    #[getter]
    fn dt(&self) -> f64 {
        self.env.config().episode.dt
    }

    /// Fastest linear speed of the robot, m/s (`sim.robot.v_max`; it does not reverse).
    #[getter]
    fn v_max(&self) -> f64 {
        self.env.config().robot.v_max
    }

    /// Largest turn rate magnitude of the robot, rad/s (`sim.robot.omega_max`).
    #[getter]
    fn omega_max(&self) -> f64 {
        self.env.config().robot.omega_max
    }
}

/// `n` environments of one family stepped together: each call steps (or resets) every
/// environment in Rust threads with the GIL released and returns the stacked observations.
#[pyclass(module = "nav_gym._nav")]
pub struct VecEnv {
    envs: Vec<NavEnv>,
    map_len: usize,
}

#[pymethods]
impl VecEnv {
    /// `n` environments, each as [`Env`]'s constructor makes one.
    #[new]
    #[pyo3(signature = (n, scenarios = "warehouse", sets = Vec::new(), config = None, profile = None))]
    fn new(
        n: usize,
        scenarios: &str,
        sets: Vec<String>,
        config: Option<PathBuf>,
        profile: Option<String>,
    ) -> PyResult<Self> {
        if n == 0 {
            return Err(PyValueError::new_err("n must be at least 1"));
        }
        let (cfg, spec) = load(scenarios, &sets, config.as_deref(), profile.as_deref())?;
        let map_len = cfg.local_map.channels.len() * cfg.local_map.size * cfg.local_map.size;
        let envs = (0..n)
            .map(|_| {
                NavEnv::new(
                    cfg.sim.clone(),
                    spec.clone(),
                    cfg.lidar,
                    cfg.local_map.clone(),
                )
            })
            .collect::<nav_sim::Result<Vec<_>>>()
            .map_err(value_error)?;
        Ok(VecEnv { envs, map_len })
    }

    /// One call for all environments: environment `i` is reset to layout `resets[i]` when that
    /// is not None, else stepped with `actions[i]`, or with the continuous command
    /// `commands[i]` = (v m/s, ω rad/s) when `commands` is given (then `actions` is ignored).
    /// Returns the stacked maps and states (float32 little-endian bytes, `n x C x S x S` and
    /// `n x 5`), the rewards, terminated and truncated flags (0 and False for a reset) and the
    /// events.
    #[allow(clippy::type_complexity)]
    #[pyo3(signature = (actions, resets, commands = None))]
    fn step_or_reset<'py>(
        &mut self,
        py: Python<'py>,
        actions: Vec<usize>,
        resets: Vec<Option<u64>>,
        commands: Option<Vec<(f64, f64)>>,
    ) -> PyResult<(
        Bound<'py, PyBytes>,
        Bound<'py, PyBytes>,
        Vec<f64>,
        Vec<bool>,
        Vec<bool>,
        Vec<Option<&'static str>>,
    )> {
        use rayon::prelude::*;
        let n = self.envs.len();
        if actions.len() != n || resets.len() != n {
            return Err(PyValueError::new_err(format!(
                "{} actions and {} resets for {n} environments",
                actions.len(),
                resets.len()
            )));
        }
        let na = self.envs[0].num_actions();
        if let Some(c) = &commands {
            if c.len() != n {
                return Err(PyValueError::new_err(format!(
                    "{} commands for {n} environments",
                    c.len()
                )));
            }
            if let Some((v, w)) = c.iter().find(|(v, w)| !(v.is_finite() && w.is_finite())) {
                return Err(PyValueError::new_err(format!(
                    "command ({v}, {w}): non-finite"
                )));
            }
        } else if let Some(a) = actions.iter().find(|&&a| a >= na) {
            return Err(PyValueError::new_err(format!("action {a} out of 0..{na}")));
        }
        if let Some(i) = (0..n).find(|&i| resets[i].is_none() && self.envs[i].is_done()) {
            return Err(PyValueError::new_err(format!(
                "environment {i}: step before reset, or after its episode ended: reset it"
            )));
        }
        let envs = &mut self.envs;
        // Step (or reset) and pack each environment's observation in its own thread.
        type Out = (f64, bool, bool, Option<nav_sim::Event>, Vec<u8>, Vec<u8>);
        let commands = commands.as_deref();
        let out: Vec<nav_sim::Result<Out>> = py.allow_threads(|| {
            envs.par_iter_mut()
                .enumerate()
                .zip(actions.par_iter().zip(resets.par_iter()))
                .map(|((i, env), (&a, r))| {
                    let (rw, te, tr, ev) = match r {
                        Some(seed) => {
                            env.reset(*seed)?;
                            (0.0, false, false, None)
                        }
                        None => {
                            let s = match commands {
                                Some(c) => env.try_step_command(c[i].0, c[i].1)?,
                                None => env.step(a),
                            };
                            (s.reward, s.terminated, s.truncated, s.info.event)
                        }
                    };
                    let bytes =
                        |v: &[f32]| v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
                    Ok((rw, te, tr, ev, bytes(env.obs_map()), bytes(env.obs_aux())))
                })
                .collect()
        });
        let mut rewards = Vec::with_capacity(n);
        let (mut term, mut trunc, mut events) = (Vec::new(), Vec::new(), Vec::new());
        let mut maps = Vec::with_capacity(n * self.map_len * 4);
        let mut states = Vec::with_capacity(n * nav_sim::AUX_LEN * 4);
        for r in out {
            let (rw, te, tr, ev, m, st) = r.map_err(value_error)?;
            rewards.push(rw);
            term.push(te);
            trunc.push(tr);
            events.push(ev.map(event_name));
            maps.extend_from_slice(&m);
            states.extend_from_slice(&st);
        }
        Ok((
            PyBytes::new(py, &maps),
            PyBytes::new(py, &states),
            rewards,
            term,
            trunc,
            events,
        ))
    }

    /// Number of environments.
    #[getter]
    fn num_envs(&self) -> usize {
        self.envs.len()
    }
}

/// The extension module `nav_gym._nav`.
#[pymodule]
fn _nav(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Env>()?;
    m.add_class::<VecEnv>()?;
    Ok(())
}
