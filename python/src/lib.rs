//! `mavteam` for Python: the core model on numpy arrays, for optimisers of one's own (pycma,
//! Nevergrad, EvoTorch, evosax). Every function is a thin shell over the crates `mav-evolve` runs:
//! settings through the core's one loader, evaluation through the batched path the GA runs
//! (`batch::evaluate_teams`), episodes through `run_episode`, genome files through `GenomeFile`; so a
//! result equals `mav-evolve`'s for the same genome, settings and seeds, bit for bit. The GIL is
//! released while the model runs.

use std::path::{Path, PathBuf};

use mavteam_core::batch::Isa;
use mavteam_core::episode::{StepObserver, World};
use mavteam_core::{Architecture, Cause, EvolutionConfig, GenomeFile, Network, Provenance};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// A Rust error as the ValueError Python sees (its message names the file and the field).
fn value_error(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// What a run is: scenario, fitness and network architecture, from a scenario settings file or an
/// evolution config (the same files, and the same loader, as every mavteam binary).
#[pyclass(module = "mavteam", frozen)]
#[derive(Clone)]
struct Settings {
    config: EvolutionConfig,
    path: Option<PathBuf>,
}

#[pymethods]
impl Settings {
    /// The settings of `path` (YAML: scenario settings or an evolution config); without one, the
    /// paper's scenario, fitness and network.
    #[new]
    #[pyo3(signature = (path=None, team_size=None))]
    fn new(path: Option<PathBuf>, team_size: Option<usize>) -> PyResult<Self> {
        let mut config = match &path {
            Some(p) => mavteam_core::load_config(p).map_err(value_error)?,
            None => EvolutionConfig::default(),
        };
        if let Some(k) = team_size {
            config.scenario.team_size = k;
            config.scenario.validate().map_err(|e| value_error(format!("team_size: {e}")))?;
        }
        Ok(Settings { config, path })
    }

    /// The network architecture genomes of these settings have (`paper3d-8in-4out`, ...).
    #[getter]
    fn architecture(&self) -> &'static str {
        self.config.ga.architecture.name()
    }

    /// Genes per genome of that architecture.
    #[getter]
    fn genes(&self) -> usize {
        self.config.ga.architecture.genes()
    }

    #[getter]
    fn team_size(&self) -> usize {
        self.config.scenario.team_size
    }

    /// The whole effective config as JSON (what a genome's provenance records).
    fn to_json(&self) -> String {
        serde_json::to_string(&self.config.to_value()).unwrap_or_default()
    }

    fn __repr__(&self) -> String {
        match &self.path {
            Some(p) => format!("Settings({:?}, team_size={})", p.display().to_string(), self.config.scenario.team_size),
            None => format!("Settings(None, team_size={})", self.config.scenario.team_size),
        }
    }
}

/// `settings` as given: a Settings, a path, or None (the paper's).
fn settings_of(settings: Option<&Bound<'_, PyAny>>) -> PyResult<Settings> {
    match settings {
        None => Settings::new(None, None),
        Some(s) if s.is_none() => Settings::new(None, None),
        Some(s) => {
            if let Ok(s) = s.cast::<Settings>() {
                return Ok(s.get().clone());
            }
            match s.extract::<PathBuf>() {
                Ok(p) => Settings::new(Some(p), None),
                Err(_) => Err(PyTypeError::new_err(format!("settings: expected a mavteam.Settings, a path or None, got {}", s.get_type().name()?))),
            }
        }
    }
}

/// Networks of `genomes` (one per row), each with the settings' gene count.
fn networks(a: numpy::ndarray::ArrayView2<'_, f64>, architecture: Architecture) -> PyResult<Vec<Network>> {
    let (rows, cols) = a.dim();
    if cols != architecture.genes() {
        return Err(PyValueError::new_err(format!(
            "genomes: expected shape (P, {}) for {} genomes, got ({rows}, {cols})",
            architecture.genes(),
            architecture.name()
        )));
    }
    if rows == 0 {
        return Err(PyValueError::new_err("genomes: expected at least one row"));
    }
    a.rows()
        .into_iter()
        .enumerate()
        .map(|(i, row)| {
            if let Some(j) = row.iter().position(|g| !g.is_finite()) {
                return Err(PyValueError::new_err(format!("genomes[{i}, {j}]: expected a finite number, got {}", row[j])));
            }
            Network::with_architecture(architecture, row.to_vec()).map_err(value_error)
        })
        .collect()
}

/// Fly each genome's team once per seed and score it as the GA does (equation (1) with the
/// settings' fitness section), on the batched path.
///
/// Returns a dict of arrays of length P: `fitness`, `alpha` (GU), `beta` (FU), `successes`,
/// `success_rate`, `hits`, `mav_steps`, and one per end cause (`detonated`, `exited`, ...: MAVs
/// summed over the tests).
#[pyfunction]
#[pyo3(signature = (genomes, seeds, settings=None, threads=None))]
fn evaluate<'py>(
    py: Python<'py>,
    genomes: PyReadonlyArray2<'py, f64>,
    seeds: PyReadonlyArray1<'py, u64>,
    settings: Option<&Bound<'py, PyAny>>,
    threads: Option<usize>,
) -> PyResult<Bound<'py, PyDict>> {
    let settings = settings_of(settings)?;
    let config = &settings.config;
    let networks = networks(genomes.as_array(), config.ga.architecture)?;
    let seeds: Vec<u64> = seeds.as_array().to_vec();
    if seeds.is_empty() {
        return Err(PyValueError::new_err("seeds: expected at least one seed"));
    }
    if threads == Some(0) {
        return Err(PyValueError::new_err("threads: expected at least 1 (or None: one per core)"));
    }
    let run = || mavteam_core::batch::evaluate_teams(Isa::detect(), &config.scenario, &networks, seeds.len(), &|_, test| seeds[test], &config.fitness);
    // None: rayon's global pool (one thread per core), built once for the process; an optimiser
    // calls this in a loop, so a pool of its own is built only when a count is asked for.
    let scores = py.detach(|| match threads {
        Some(n) => rayon::ThreadPoolBuilder::new().num_threads(n).build().map(|pool| pool.install(run)),
        None => Ok(run()),
    });
    let scores = scores.map_err(value_error)?;
    let out = PyDict::new(py);
    let column = |f: &dyn Fn(&mavteam_core::TeamEvaluation) -> f64| scores.iter().map(f).collect::<Vec<f64>>();
    out.set_item("fitness", column(&|e| e.fitness).into_pyarray(py))?;
    out.set_item("alpha", column(&|e| e.alpha).into_pyarray(py))?;
    out.set_item("beta", column(&|e| e.beta).into_pyarray(py))?;
    out.set_item("success_rate", column(&|e| e.success_rate()).into_pyarray(py))?;
    let count = |f: &dyn Fn(&mavteam_core::TeamEvaluation) -> u64| scores.iter().map(f).collect::<Vec<u64>>();
    out.set_item("successes", count(&|e| e.successes as u64).into_pyarray(py))?;
    out.set_item("hits", count(&|e| e.hits as u64).into_pyarray(py))?;
    out.set_item("mav_steps", count(&|e| e.mav_steps).into_pyarray(py))?;
    for c in Cause::ALL {
        out.set_item(c.as_str(), count(&|e| e.cause_count(c) as u64).into_pyarray(py))?;
    }
    Ok(out)
}

/// What [`episode`] records at every step: each MAV's state (ended MAVs keep their last one).
#[derive(Default)]
struct Trace {
    position: Vec<f64>,
    attitude: Vec<f64>,
    energy: Vec<u32>,
    flying: Vec<bool>,
    command: Vec<f64>,
    /// The signal output of each command, and the mean signal each MAV heard at the step.
    signal: Vec<f64>,
    heard: Vec<f64>,
    /// The target's true centre at each state.
    target: Vec<f64>,
    states: usize,
}

impl StepObserver for Trace {
    fn observe(&mut self, world: &World, commands: Option<&[mavteam_core::Command]>) {
        for (i, m) in world.mavs.iter().enumerate() {
            self.position.extend(m.position.to_array());
            let q = m.attitude;
            self.attitude.extend([q.w, q.x, q.y, q.z]);
            self.energy.push(m.energy);
            self.flying.push(m.flying());
            if let Some(c) = commands {
                let c = c[i];
                self.command.extend([c.yaw, c.pitch, c.roll, c.detonate as u8 as f64]);
                self.signal.push(c.signal);
                self.heard.push(if m.flying() { world.heard(i).mean[0] } else { 0.0 });
            }
        }
        self.target.extend(world.target().to_array());
        self.states += 1;
    }
}

/// Fly one episode of `genome`'s team (the scalar path, as the sim node) and return its trace:
/// `position` (T+1, N, 3) GU in the world's ENU frame, `attitude` (T+1, N, 4) quaternions w, x, y, z
/// (body FLU to world), `energy` (T+1, N) FU, `flying` (T+1, N), `command` (T, N, 4) yaw, pitch,
/// roll (paper's signs, -1..1) and detonate (0/1) chosen at each step, `signal` (T, N) its
/// self-organised signal output (0 without one), `heard` (T, N) the mean signal the MAV heard at the
/// step (docs/model.md "Signals between teammates"), `target` (T+1, 3) the target's true centre,
/// and `outcome`: the dict
/// `mav-evolve episode` prints. Row 0 is the start; row T the end.
#[pyfunction]
#[pyo3(signature = (genome, seed, settings=None))]
fn episode<'py>(py: Python<'py>, genome: PyReadonlyArray1<'py, f64>, seed: u64, settings: Option<&Bound<'py, PyAny>>) -> PyResult<Bound<'py, PyDict>> {
    let settings = settings_of(settings)?;
    let genes = genome.as_array();
    let network = networks(genes.view().insert_axis(numpy::ndarray::Axis(0)), settings.config.ga.architecture)?.remove(0);
    let scenario = &settings.config.scenario;
    let (trace, outcome) = py.detach(|| {
        let mut trace = Trace::default();
        let world = mavteam_core::run_episode(scenario, &network, seed, Some(&mut trace));
        (trace, serde_json::to_string(&world.outcome()))
    });
    let n = scenario.team_size;
    let t = trace.states;
    let shaped3 = |v: Vec<f64>, rows: usize, k: usize| -> PyResult<Bound<'py, PyArray3<f64>>> {
        Ok(numpy::ndarray::Array3::from_shape_vec((rows, n, k), v).map_err(value_error)?.into_pyarray(py))
    };
    let out = PyDict::new(py);
    out.set_item("position", shaped3(trace.position, t, 3)?)?;
    out.set_item("attitude", shaped3(trace.attitude, t, 4)?)?;
    out.set_item("command", shaped3(trace.command, t.saturating_sub(1), 4)?)?;
    out.set_item("target", numpy::ndarray::Array2::from_shape_vec((t, 3), trace.target).map_err(value_error)?.into_pyarray(py))?;
    for (key, values) in [("signal", trace.signal), ("heard", trace.heard)] {
        out.set_item(key, numpy::ndarray::Array2::from_shape_vec((t.saturating_sub(1), n), values).map_err(value_error)?.into_pyarray(py))?;
    }
    let energy: Bound<'py, PyArray2<u32>> = numpy::ndarray::Array2::from_shape_vec((t, n), trace.energy).map_err(value_error)?.into_pyarray(py);
    out.set_item("energy", energy)?;
    let flying: Bound<'py, PyArray2<bool>> = numpy::ndarray::Array2::from_shape_vec((t, n), trace.flying).map_err(value_error)?.into_pyarray(py);
    out.set_item("flying", flying)?;
    let json = py.import("json")?;
    out.set_item("outcome", json.call_method1("loads", (outcome.map_err(value_error)?,))?)?;
    Ok(out)
}

/// A genome file's genes, architecture and provenance (a dict), as `mav-evolve` and the nodes read
/// it: a bad file is a ValueError naming the file and the field.
#[pyfunction]
fn load_genome<'py>(py: Python<'py>, path: PathBuf) -> PyResult<(Bound<'py, PyArray1<f64>>, String, Bound<'py, PyAny>)> {
    let file = GenomeFile::load(&path).map_err(value_error)?;
    let provenance = serde_json::to_string(&file.provenance).map_err(value_error)?;
    let provenance = py.import("json")?.call_method1("loads", (provenance,))?;
    Ok((file.genes.clone().into_pyarray(py), file.architecture, provenance))
}

/// Write a genome file (checked as the loader will read it). `provenance` is a dict of the genome
/// format's provenance fields (`tool` at least; docs/genome-format.md); `settings`, if given, is
/// recorded in it with its hash, so the file says what it was evolved for.
#[pyfunction]
#[pyo3(signature = (path, genes, provenance, architecture=None, settings=None))]
fn save_genome(
    py: Python<'_>,
    path: PathBuf,
    genes: PyReadonlyArray1<'_, f64>,
    provenance: &Bound<'_, PyAny>,
    architecture: Option<&str>,
    settings: Option<&Bound<'_, PyAny>>,
) -> PyResult<()> {
    let architecture = match architecture {
        Some(name) => Architecture::from_name(name).ok_or_else(|| {
            let known: Vec<&str> = Architecture::ALL.iter().map(|a| a.name()).collect();
            PyValueError::new_err(format!("architecture: expected one of {known:?}, got {name:?}"))
        })?,
        None => settings_of(settings)?.config.ga.architecture,
    };
    let text: String = py.import("json")?.call_method1("dumps", (provenance,))?.extract()?;
    let mut provenance: Provenance = serde_json::from_str(&text).map_err(|e| value_error(format!("provenance: {e}")))?;
    if let Some(s) = settings.filter(|s| !s.is_none()) {
        let value = settings_of(Some(s))?.config.to_value();
        provenance.settings_hash = Some(mavteam_core::genome::settings_hash(&value));
        provenance.settings = Some(value);
    }
    let network = Network::with_architecture(architecture, genes.as_array().to_vec()).map_err(|e| value_error(format!("genes: {e}")))?;
    GenomeFile::of_network(&network, provenance).save(Path::new(&path)).map_err(value_error)
}

#[pymodule]
fn mavteam(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Settings>()?;
    m.add_function(wrap_pyfunction!(evaluate, m)?)?;
    m.add_function(wrap_pyfunction!(episode, m)?)?;
    m.add_function(wrap_pyfunction!(load_genome, m)?)?;
    m.add_function(wrap_pyfunction!(save_genome, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
