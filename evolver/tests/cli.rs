//! The `mav-evolve` binary end to end: subcommands, output files, determinism, resume, plots.

use std::collections::BTreeMap;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use mavteam_core::{GenomeFile, Provenance, GENE_COUNT};
use mavteam_evolver::ga::GenerationStats;
use mavteam_evolver::table::{self, SummaryRow};
use serde_json::Value;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_mav-evolve"))
}

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap().to_path_buf()
}

fn run_ok(cmd: &mut Command) -> Output {
    let out = cmd.output().expect("mav-evolve runs");
    assert!(out.status.success(), "{cmd:?} failed: {}", String::from_utf8_lossy(&out.stderr));
    out
}

fn json_of(out: &Output) -> Value {
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| panic!("not JSON ({e}): {}", String::from_utf8_lossy(&out.stdout)))
}

struct TempDir(PathBuf);

impl TempDir {
    fn new(name: &str) -> Self {
        let p = std::env::temp_dir().join(format!("mavteam-test-{name}-{}", std::process::id()));
        let _ = fs::remove_dir_all(&p);
        fs::create_dir_all(&p).unwrap();
        TempDir(p)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = fs::remove_dir_all(&self.0);
    }
}

/// A small but complete GA config: 20 teams, 4 tests each.
const SMALL: &str = "
ga:
  population: 20
  parents: 2
  offspring_per_parent: 10
  tests_per_team: 4
  generations: 12
  replications: 2
  checkpoint_every: 4
  validation_episodes: 20
  seed: 7
";

fn small_config(dir: &Path, extra: &str) -> PathBuf {
    let p = dir.join("small.yaml");
    fs::write(&p, format!("{SMALL}{extra}")).unwrap();
    p
}

fn files_of(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.insert(p.strip_prefix(dir).unwrap().display().to_string(), fs::read(&p).unwrap());
            }
        }
    }
    out
}

fn evolve(config: &Path, out: &Path, threads: &str, extra: &[&str]) -> Value {
    json_of(&run_ok(
        bin().args(["evolve", "--quiet", "--no-timing", "--config"]).arg(config).arg("--out").arg(out).args(extra).env("RAYON_NUM_THREADS", threads),
    ))
}

fn write_genome(dir: &Path, name: &str, genes: [f64; GENE_COUNT]) -> PathBuf {
    let p = dir.join(name);
    GenomeFile::new(genes, Provenance { tool: "test".into(), ..Default::default() }).save(&p).unwrap();
    p
}

#[test]
fn one_and_two_threads_write_identical_bytes() {
    let t = TempDir::new("threads");
    let cfg = small_config(&t.0, "");
    evolve(&cfg, &t.0.join("one"), "1", &[]);
    evolve(&cfg, &t.0.join("two"), "2", &[]);
    let (a, b) = (files_of(&t.0.join("one")), files_of(&t.0.join("two")));
    assert!(a.contains_key("best.genome.json") && a.contains_key("rep_1/best.genome.json"), "{:?}", a.keys());
    assert_eq!(a.keys().collect::<Vec<_>>(), b.keys().collect::<Vec<_>>());
    for (name, bytes) in &a {
        assert!(bytes == &b[name], "{name} differs between 1 and 2 threads");
    }
}

#[test]
fn resume_ends_byte_identical_to_an_uninterrupted_run() {
    let t = TempDir::new("resume");
    let cfg = small_config(&t.0, "");
    evolve(&cfg, &t.0.join("straight"), "2", &[]);
    let partial = t.0.join("interrupted");
    // Stop in replication 1 at generation 6 (checkpoint at 4), then again before it completes.
    let stopped = evolve(&cfg, &partial, "2", &["--stop-after", "19"]);
    assert_eq!(stopped["stopped_early"], true);
    assert!(partial.join("rep_1/checkpoint.json").exists());
    assert!(!partial.join("best.genome.json").exists());
    evolve(&cfg, &partial, "1", &["--resume", "--stop-after", "2"]);
    evolve(&cfg, &partial, "2", &["--resume"]);
    let (a, b) = (files_of(&t.0.join("straight")), files_of(&partial));
    assert_eq!(a.keys().collect::<Vec<_>>(), b.keys().collect::<Vec<_>>());
    for (name, bytes) in &a {
        assert!(bytes == &b[name], "{name} differs after resume");
    }
}

#[test]
fn resume_refuses_other_settings() {
    let t = TempDir::new("resume-other");
    let cfg = small_config(&t.0, "");
    evolve(&cfg, &t.0.join("run"), "2", &["--stop-after", "3"]);
    let out = bin().args(["evolve", "--quiet", "--resume", "--seed", "8", "--config"]).arg(&cfg).arg("--out").arg(t.0.join("run")).output().unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("config.json"), "{}", String::from_utf8_lossy(&out.stderr));
}

#[test]
fn stats_have_the_documented_columns_and_rows() {
    let t = TempDir::new("stats");
    let cfg = small_config(&t.0, "");
    let out = t.0.join("run");
    bin().args(["evolve", "--quiet", "--config"]).arg(&cfg).arg("--out").arg(&out).status().unwrap();
    let stats = fs::read_to_string(out.join("stats.csv")).unwrap();
    let header = stats.lines().next().unwrap();
    assert_eq!(
        header,
        "replication,generation,fitness_max,fitness_mean,fitness_min,distance_mean,distance_min,energy_mean,success_pct_mean,success_pct_best,hits,detonated,exited,out_of_energy,collided,crashed,survived,mav_steps,wall_s"
    );
    let rows: Vec<GenerationStats> = table::read(&out.join("stats.csv")).unwrap();
    assert_eq!(rows.len(), 24);
    for r in rows.iter().map(|r| &r.figures) {
        assert!(r.fitness_max >= r.fitness_mean && r.fitness_mean >= r.fitness_min, "max >= mean >= min fitness: {r:?}");
        // Each test of the average team accounts for all 4 MAVs.
        let causes = r.detonated + r.exited + r.out_of_energy + r.collided + r.crashed + r.survived;
        assert!((causes - 4.0).abs() < 1e-9, "causes sum to the team size: {r:?}");
        assert_eq!(r.crashed, 0.0, "no buildings, no crashes");
        assert!(r.mav_steps > 0.0);
        // The paper's target: a hit is a success, and a test has at most one.
        assert!((r.hits * 100.0 - r.success_pct_mean).abs() < 1e-6, "hits per test = success share: {r:?}");
    }
    assert!(rows.iter().any(|r| r.figures.wall_s > 0.0), "wall clock recorded without --no-timing");
    let summary = fs::read_to_string(out.join("summary.csv")).unwrap();
    assert!(summary.starts_with("generation,fitness_max,"));
    let means: Vec<SummaryRow> = table::read(&out.join("summary.csv")).unwrap();
    assert_eq!(means.len(), 12);
    // Generation g's row is the mean of the two replications' rows.
    let (a, b) = (&rows[3].figures, &rows[12 + 3].figures);
    assert_eq!((rows[15].replication, rows[15].generation, means[3].generation, means[3].replications), (1, 3, 3, 2));
    assert_eq!(means[3].figures.fitness_max, (a.fitness_max + b.fitness_max) / 2.0);
    let best = GenomeFile::load(&out.join("best.genome.json")).unwrap();
    assert_eq!(best.provenance.seed, Some(7));
    assert_eq!(best.provenance.generation, Some(11));
    assert!(best.provenance.settings_hash.as_deref().unwrap().starts_with("sha256:"));
}

#[test]
fn plot_writes_every_figure() {
    let t = TempDir::new("plot");
    let cfg = small_config(&t.0, "scenario:\n  team_size: 1\n");
    let out = t.0.join("run");
    evolve(&cfg, &out, "2", &["--generations", "4"]);
    let listed = String::from_utf8(run_ok(bin().arg("plot").arg(&out)).stdout).unwrap();
    for fig in ["fig4_fitness", "fig5_distance", "fig6_energy", "fig7_success", "fig8_causes", "fig10_single_mav_success"] {
        let png = fs::read(out.join(format!("plots/{fig}.png"))).unwrap_or_else(|_| panic!("{fig}.png missing; listed {listed}"));
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n", "{fig}.png is a PNG");
        assert!(png.len() > 5000, "{fig}.png has content");
        let svg = fs::read_to_string(out.join(format!("plots/{fig}.svg"))).unwrap();
        assert!(svg.contains("<svg") && svg.contains("generation"), "{fig}.svg has an axis label");
    }
    // A held-out evaluation saved in the run goes onto Fig. 7, with its interval; the saved file is
    // what evaluate printed.
    let fig7 = || fs::read_to_string(out.join("plots/fig7_success.svg")).unwrap();
    assert!(!fig7().contains("held out"));
    let saved = out.join("evaluation.json");
    let printed = json_of(&run_ok(
        bin()
            .args(["evaluate", "--episodes", "40", "--seed", "1000000", "--team-size", "1", "--genome"])
            .arg(out.join("best.genome.json"))
            .arg("--save")
            .arg(&saved),
    ));
    assert_eq!(serde_json::from_str::<Value>(&fs::read_to_string(&saved).unwrap()).unwrap(), printed);
    run_ok(bin().arg("plot").arg(&out));
    let rate = 100.0 * printed["success_rate"].as_f64().unwrap();
    let (lo, hi) = (100.0 * printed["ci95"][0].as_f64().unwrap(), 100.0 * printed["ci95"][1].as_f64().unwrap());
    let label = format!("held out (40 episodes from seed 1000000, 95% CI): {rate:.1}% [{lo:.1}, {hi:.1}]");
    assert!(fig7().contains(&label), "{label} not in Fig. 7");
    fs::write(&saved, "{\"episodes\": 3}").unwrap();
    let bad = bin().arg("plot").arg(&out).output().unwrap();
    assert!(!bad.status.success() && String::from_utf8_lossy(&bad.stderr).contains("evaluation.json"), "{}", String::from_utf8_lossy(&bad.stderr));
}

#[test]
fn evaluate_a_genome_that_detonates_at_once() {
    let t = TempDir::new("evaluate");
    let mut genes = [0.0; GENE_COUNT];
    genes[28] = 1.0;
    let g = write_genome(&t.0, "boom.genome.json", genes);
    let v = json_of(&run_ok(bin().args(["evaluate", "--episodes", "50", "--seed", "1000", "--genome"]).arg(&g)));
    assert_eq!(v["episodes"], 50);
    assert_eq!(v["success_rate"], 0.0);
    assert_eq!(v["causes"]["detonated"], 200);
    assert_eq!(v["mean_steps"], 1.0);
    let ci = v["ci95"].as_array().unwrap();
    assert_eq!(ci[0], 0.0);
    assert!(ci[1].as_f64().unwrap() > 0.0 && ci[1].as_f64().unwrap() < 0.1);
    // The closest of four detonations at the corners is at least ~300 GU from the central area.
    assert!(v["mean_closest_detonation_gu"].as_f64().unwrap() > 250.0);
    let solo = json_of(&run_ok(bin().args(["evaluate", "--episodes", "10", "--seed", "1", "--team-size", "1", "--genome"]).arg(&g)));
    assert_eq!(solo["causes"]["detonated"], 10);
}

#[test]
fn evaluate_agrees_with_single_episodes() {
    let g = repo().join("params/genomes/default.genome.json");
    let v = json_of(&run_ok(bin().args(["evaluate", "--episodes", "20", "--seed", "500", "--genome"]).arg(&g)));
    let mut successes = 0;
    for seed in 500..520 {
        let e = json_of(&run_ok(bin().args(["episode", "--seed", &seed.to_string(), "--genome"]).arg(&g)));
        successes += e["success"].as_bool().unwrap() as u64;
    }
    assert_eq!(v["successes"].as_u64().unwrap(), successes);
}

#[test]
fn inputs_prints_the_discretised_values() {
    let v = json_of(&run_ok(bin().args(["inputs", "--position", "100,100,100", "--heading", "0", "--pitch", "10", "--roll", "-20", "--target", "100,200,15"])));
    assert!((v["angle_deg"].as_f64().unwrap() - 90.0).abs() < 1e-9);
    assert_eq!(v["gray"], serde_json::json!([0, 1, 1, 1]));
    assert_eq!(v["pitch"], 0.1);
    assert_eq!(v["roll"], -0.2);
    assert_eq!(v["delta_h"], -0.2);
    assert_eq!(v["distance"], 0.9, "131.2 GU is in (91.19, 167.38]");
    let bad = bin().args(["inputs", "--position", "1,2", "--heading", "0", "--target", "0,0,0"]).output().unwrap();
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--position"));
}

#[test]
fn episode_prints_the_schema_and_traces() {
    let t = TempDir::new("episode");
    let g = repo().join("params/genomes/default.genome.json");
    let trace = t.0.join("trace.csv");
    let out = run_ok(bin().args(["episode", "--seed", "3", "--trace"]).arg(&trace).arg("--genome").arg(&g));
    let v = json_of(&out);
    for key in ["seed", "success", "steps", "closest_detonation_gu", "energy_retained", "mavs"] {
        assert!(v.get(key).is_some(), "missing {key}");
    }
    let mavs = v["mavs"].as_array().unwrap();
    assert_eq!(mavs.len(), 4);
    for m in mavs {
        assert!(["detonated", "exited", "out_of_energy", "collided", "survived"].contains(&m["cause"].as_str().unwrap()));
        assert_eq!(m["position"].as_array().unwrap().len(), 3);
    }
    let csv = fs::read_to_string(&trace).unwrap();
    assert!(csv.starts_with("step,mav,status,"));
    let ends = csv.lines().filter(|l| !l.contains(",flying,") && !l.starts_with("step")).count();
    assert_eq!(ends, 4, "one end row per MAV");
    // Identical on a second run.
    assert_eq!(run_ok(bin().args(["episode", "--seed", "3", "--genome"]).arg(&g)).stdout, out.stdout);
}

/// `episode --plot` draws the episode it prints (PNG and SVG, with a trace at the same time), and
/// refuses any other extension before it flies.
#[test]
fn episode_plots_png_and_svg() {
    let t = TempDir::new("episode-plot");
    let g = repo().join("params/genomes/urban.genome.json");
    let settings = repo().join("params/evolution-urban.yaml");
    let (png, svg, trace) = (t.0.join("e.png"), t.0.join("e.svg"), t.0.join("e.csv"));
    let args = |plot: &Path| {
        let mut c = bin();
        c.args(["episode", "--seed", "1000003", "--settings"]).arg(&settings).arg("--genome").arg(&g).arg("--plot").arg(plot);
        c
    };
    let plain = run_ok(bin().args(["episode", "--seed", "1000003", "--settings"]).arg(&settings).arg("--genome").arg(&g));
    assert_eq!(run_ok(args(&png).arg("--trace").arg(&trace)).stdout, plain.stdout, "plotting does not change the episode");
    assert!(fs::read_to_string(&trace).unwrap().starts_with("step,mav,status,"));
    let bytes = fs::read(&png).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    let (w, h) = (u32::from_be_bytes(bytes[16..20].try_into().unwrap()), u32::from_be_bytes(bytes[20..24].try_into().unwrap()));
    assert_eq!(w, 1500);
    assert!((500..900).contains(&h), "height {h}");
    run_ok(&mut args(&svg));
    let text = fs::read_to_string(&svg).unwrap();
    assert!(text.starts_with("<svg") && text.trim_end().ends_with("</svg>"));
    // One rectangle per building in each view (at least), and every MAV named with its end.
    let buildings = mavteam_core::load_settings(&settings).unwrap().world.map().buildings().len();
    assert!(text.matches("<rect").count() >= 2 * buildings, "{} rects for {buildings} buildings", text.matches("<rect").count());
    for k in 0..4 {
        assert!(text.contains(&format!("mav_{k}: ")), "mav_{k} in the key");
    }
    let bad = bin().args(["episode", "--seed", "1", "--genome"]).arg(&g).args(["--plot"]).arg(t.0.join("e.txt")).output().unwrap();
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("expected a file ending in .png or .svg"), "{}", String::from_utf8_lossy(&bad.stderr));
}

#[test]
fn bad_genomes_are_refused_with_file_and_field() {
    let t = TempDir::new("badgenome");
    let p = t.0.join("short.genome.json");
    let good = fs::read_to_string(repo().join("params/genomes/default.genome.json")).unwrap();
    let v: Value = serde_json::from_str(&good).unwrap();
    let mut short = v.clone();
    short["genes"].as_array_mut().unwrap().pop();
    fs::write(&p, serde_json::to_string(&short).unwrap()).unwrap();
    let out = bin().args(["episode", "--seed", "1", "--genome"]).arg(&p).output().unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("short.genome.json") && err.contains("genes: expected 29"), "{err}");
    let missing = bin().args(["episode", "--seed", "1", "--genome", "/nonexistent.json"]).output().unwrap();
    assert!(String::from_utf8_lossy(&missing.stderr).contains("/nonexistent.json"));
    let bad_settings = t.0.join("bad.yaml");
    fs::write(&bad_settings, "scenario:\n  team_sise: 3\n").unwrap();
    let out = bin().args(["evolve", "--quiet", "--out"]).arg(t.0.join("x")).arg("--config").arg(&bad_settings).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    // The misspelt key is the file's content: the error names its parent field and the kind, not the key.
    assert!(!out.status.success() && err.contains("bad.yaml: scenario: a field that is not in the schema") && !err.contains("team_sise"), "{err}");
}

/// Sizes a config can ask for are bounded (a typo must not abort on a failed allocation), products
/// are checked, and values that would write non-finite genes or NaN figures are refused, each naming
/// its field.
#[test]
fn absurd_sizes_and_ranges_are_refused_with_the_field() {
    let t = TempDir::new("absurd");
    for (replace, field) in [
        ("population: 20", "ga.population"),
        ("tests_per_team: 4", "ga.tests_per_team"),
        ("validation_episodes: 20", "ga.validation_episodes"),
        ("offspring_per_parent: 10", "ga.offspring_per_parent"),
    ] {
        let key = replace.split(':').next().unwrap();
        for value in ["100000000", "4294967295", "0"] {
            let value = if key == "offspring_per_parent" && value == "0" { "9223372036854775807" } else { value };
            let cfg = t.0.join("absurd.yaml");
            fs::write(&cfg, SMALL.replace(replace, &format!("{key}: {value}"))).unwrap();
            let out = bin().args(["evolve", "--quiet", "--out"]).arg(t.0.join("run")).arg("--config").arg(&cfg).output().unwrap();
            let err = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.code(), Some(1), "{key}: {value}: {err}");
            assert!(err.contains("absurd.yaml") || err.contains(field), "{key}: {value}: {err}");
            assert!(err.contains(field), "{key}: {value} names {field}: {err}");
        }
    }
    for extra in ["  init_range: 1.0e308\n", "  mutation_range: 1.0e308\n"] {
        let cfg = t.0.join("range.yaml");
        fs::write(&cfg, format!("{SMALL}{extra}")).unwrap();
        let out = bin().args(["evolve", "--quiet", "--out"]).arg(t.0.join("run")).arg("--config").arg(&cfg).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success() && err.contains(extra.trim().split(':').next().unwrap()), "{err}");
    }
    assert!(!t.0.join("run").exists(), "nothing written for a refused config");
}

/// Every count on the command line is bounded before anything is allocated or flown, and a seed
/// range that would wrap is refused; each refusal names its flag or field.
#[test]
fn command_line_counts_are_bounded_before_anything_runs() {
    let t = TempDir::new("counts");
    let cfg = small_config(&t.0, "");
    let genome = repo().join("params/genomes/default.genome.json");
    let g = genome.to_str().unwrap();
    let c = cfg.to_str().unwrap();
    let cases: [(&[&str], &str); 8] = [
        (&["bench", "--config", c, "--generations", "4294967295"], "--generations"),
        (&["bench", "--config", c, "--generations", "0"], "--generations"),
        (&["bench", "--config", c, "--generations", "1", "--population", "100000000"], "ga.population"),
        (&["evaluate", "--genome", g, "--seed", "1", "--episodes", "18446744073709551615"], "--episodes"),
        (&["ablate", c, "--out", "/nonexistent/ablate", "--episodes", "2000000000"], "--episodes"),
        (&["episode", "--genome", g, "--seed", "18446744073709551615", "--episodes", "2"], "wrap"),
        (&["evolve", "--quiet", "--config", c, "--generations", "4294967295", "--out", "/nonexistent/run"], "ga.generations"),
        (&["episode", "--genome", g, "--seed", "1", "--team-size", "100000"], "team_size"),
    ];
    for (args, names) in cases {
        let out = bin().args(args).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {err}");
        assert!(err.contains(names), "{args:?} is refused naming {names}: {err}");
    }
}

/// `episode --mcap --episodes N` flies the seeds a `mavteam run --episodes N` flies (one JSON line
/// each, the same lines as N single episodes) and writes them as one MCAP recording; bad uses are
/// refused with the flag named.
#[test]
fn episode_exports_a_run_as_mcap() {
    let t = TempDir::new("episode-mcap");
    let g = repo().join("params/genomes/default.genome.json");
    let file = t.0.join("run.mcap");
    let out = run_ok(bin().args(["episode", "--seed", "7", "--episodes", "2", "--genome"]).arg(&g).arg("--mcap").arg(&file));
    let lines: Vec<String> = String::from_utf8(out.stdout).unwrap().lines().map(str::to_string).collect();
    for (k, seed) in ["7", "8"].iter().enumerate() {
        let single = run_ok(bin().args(["episode", "--seed", seed, "--genome"]).arg(&g));
        assert_eq!(String::from_utf8(single.stdout).unwrap().trim_end(), lines[k]);
    }
    let bytes = fs::read(&file).unwrap();
    assert_eq!(&bytes[..8], b"\x89MCAP0\r\n", "an MCAP file");
    let text = String::from_utf8_lossy(&bytes);
    for needle in ["ros2", "ros2msg", "nav_msgs/msg/Odometry", "MSG: geometry_msgs/Pose", "offered_qos_profiles", "/sim/episode"] {
        assert!(text.contains(needle), "{needle} in the file");
    }
    let bad = bin().args(["episode", "--seed", "1", "--episodes", "2", "--genome"]).arg(&g).arg("--plot").arg(t.0.join("e.png")).output().unwrap();
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--episodes 1"), "{}", String::from_utf8_lossy(&bad.stderr));
    let nowhere = bin().args(["episode", "--seed", "1", "--genome"]).arg(&g).arg("--mcap").arg("/nonexistent-dir/x.mcap").output().unwrap();
    assert!(!nowhere.status.success() && String::from_utf8_lossy(&nowhere.stderr).contains("/nonexistent-dir/x.mcap"));
}

/// `ga.validation_worlds` and `ga.validation_rank: fitness` change only how the overall best is
/// chosen: every replication evolves the same genes; its validation figures come from other
/// episodes (generated worlds); the overall best is the replication of the highest validation
/// fitness, and its note says so.
#[test]
fn validation_in_generated_worlds_ranks_replications_by_fitness() {
    let t = TempDir::new("validation-worlds");
    let plain = small_config(&t.0, "  replications: 3\n");
    let text = fs::read_to_string(&plain).unwrap().replace("  replications: 2\n", "");
    fs::write(&plain, &text).unwrap();
    let worlds = t.0.join("worlds.yaml");
    fs::write(&worlds, format!("{text}  validation_worlds: {{every: 1}}\n  validation_rank: fitness\n")).unwrap();
    let a = evolve(&plain, &t.0.join("plain"), "2", &[]);
    let b = evolve(&worlds, &t.0.join("worlds"), "2", &[]);
    let reps = |v: &Value| v["replications"].as_array().unwrap().clone();
    assert_eq!(reps(&b).len(), 3);
    for r in 0..3 {
        let genes = |run: &str| GenomeFile::load(&t.0.join(format!("{run}/rep_{r}/best.genome.json"))).unwrap().genes;
        assert_eq!(genes("plain"), genes("worlds"), "replication {r} evolves the same genes");
    }
    let fitness = |v: &Value, r: usize| reps(v)[r]["validation_fitness"].as_f64().unwrap();
    assert!((0..3).any(|r| fitness(&a, r) != fitness(&b, r)), "validated on other episodes");
    let best = (0..3).max_by(|&x, &y| fitness(&b, x).total_cmp(&fitness(&b, y)).then(y.cmp(&x))).unwrap();
    assert_eq!(b["best_replication"].as_u64().unwrap() as usize, best);
    let overall = GenomeFile::load(&t.0.join("worlds/best.genome.json")).unwrap();
    let note = overall.provenance.note.clone().unwrap();
    assert!(note.starts_with("best of 3 replications by fitness on 20 validation episodes in generated worlds"), "{note}");
    assert_eq!(overall.genes, GenomeFile::load(&t.0.join(format!("worlds/rep_{best}/best.genome.json"))).unwrap().genes);
}

#[test]
fn validation_by_the_fewest_crashes_picks_the_safest_replication() {
    let t = TempDir::new("validation-crashes");
    let seed = repo().join("params/genomes/urban.genome.json");
    // The urban genome's descendants crash in generated worlds (about one MAV in five), so the
    // replications differ in crashes.
    let text = format!(
        "ga:\n  population: 20\n  parents: 2\n  offspring_per_parent: 10\n  tests_per_team: 4\n  generations: 2\n  replications: 3\n  \
         validation_episodes: 40\n  seed: 7\n  architecture: perceptron-sonar-9\n  seed_genome: {}\n  validation_worlds: {{every: 1}}\n",
        seed.display()
    );
    let (by_fitness, by_crashes) = (t.0.join("fitness.yaml"), t.0.join("crashes.yaml"));
    fs::write(&by_fitness, format!("{text}  validation_rank: fitness\n")).unwrap();
    fs::write(&by_crashes, format!("{text}  validation_rank: crashes\n")).unwrap();
    let f = evolve(&by_fitness, &t.0.join("fitness"), "2", &[]);
    let c = evolve(&by_crashes, &t.0.join("crashes"), "2", &[]);
    let reps = |v: &Value| v["replications"].as_array().unwrap().clone();
    let fitness = |v: &Value, r: usize| reps(v)[r]["validation_fitness"].as_f64().unwrap();
    let crashed = |v: &Value, r: usize| reps(v)[r]["validation_crashed_pct"].as_f64().unwrap();
    for r in 0..3 {
        assert_eq!((fitness(&f, r), crashed(&f, r)), (fitness(&c, r), crashed(&c, r)), "replication {r}: the same validation");
    }
    let distinct: std::collections::BTreeSet<u64> = (0..3).map(|r| crashed(&c, r).to_bits()).collect();
    assert!(distinct.len() > 1 && (0..3).all(|r| crashed(&c, r) > 0.0), "the replications crash, and not alike: {c}");
    let fewest = (0..3).min_by(|&x, &y| crashed(&c, x).total_cmp(&crashed(&c, y)).then(fitness(&c, y).total_cmp(&fitness(&c, x))).then(x.cmp(&y))).unwrap();
    assert_eq!(c["best_replication"].as_u64().unwrap() as usize, fewest, "{c}");
    let overall = GenomeFile::load(&t.0.join("crashes/best.genome.json")).unwrap();
    let note = overall.provenance.note.clone().unwrap();
    assert!(note.starts_with("best of 3 replications by the fewest crashes on 40 validation episodes in generated worlds"), "{note}");
    assert!(note.contains(&format!("{:.1}% of MAVs crashed", crashed(&c, fewest))), "{note}");
    assert_eq!(overall.genes, GenomeFile::load(&t.0.join(format!("crashes/rep_{fewest}/best.genome.json"))).unwrap().genes);
    assert_ne!(f["best_replication"], c["best_replication"], "here the two rules pick differently");
}

/// scripts/grid-worlds.py writes the benchmark grids of docs/performance.md: about N buildings each
/// (20, 192, 1976), worlds and settings that load, validate (every start and the target area clear
/// of buildings) and run a generation of `mav-evolve bench`.
#[test]
fn the_benchmark_grid_worlds_load_and_run() {
    let t = TempDir::new("grid-worlds");
    let script = repo().join("scripts/grid-worlds.py");
    let out = Command::new("python3").arg(&script).arg(&t.0).args(["20", "200", "2000"]).output().expect("python3 runs");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    for (n, buildings) in [(20, 20), (200, 192), (2000, 1976)] {
        let world = fs::read_to_string(t.0.join(format!("worlds/grid-{n}.yaml"))).unwrap();
        assert_eq!(world.matches("centre:").count(), buildings, "grid-{n}");
        let config = t.0.join(format!("grid-{n}-sonar.yaml"));
        assert!(fs::read_to_string(&config).unwrap().contains("architecture: perceptron-sonar-9"), "params/evolution-urban.yaml's GA");
        let out = run_ok(bin().args(["bench", "--generations", "1", "--population", "20", "--path", "batched", "--config"]).arg(&config));
        let stdout = String::from_utf8_lossy(&out.stdout);
        let figures: Value = serde_json::from_str(stdout.lines().find(|l| l.starts_with("{\"figures\"")).expect("bench prints its figures")).unwrap();
        assert!(figures["figures"][0]["mav_steps"].as_u64().unwrap() > 1000, "grid-{n}: {figures}");
    }
    let again = TempDir::new("grid-worlds-again");
    run_ok(Command::new("python3").arg(&script).arg(&again.0).arg("2000"));
    assert_eq!(fs::read(again.0.join("worlds/grid-2000.yaml")).unwrap(), fs::read(t.0.join("worlds/grid-2000.yaml")).unwrap(), "the same bytes every run");
}
