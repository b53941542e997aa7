//! `mav-evolve sweep` and `merge`: the emitted Slurm script run here, task by task, with the array
//! index set as Slurm sets it; re-runs skip; merge gathers; a task equals its plain `evolve` run.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;

use mavteam_evolver::sweep::SweepRow;
use mavteam_evolver::table::{self, SummaryRow};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_mav-evolve"))
}

fn ok(cmd: &mut Command) -> String {
    let out = cmd.output().expect("runs");
    assert!(out.status.success(), "{cmd:?} failed: {}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout).unwrap()
}

struct TempDir(PathBuf);

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = fs::remove_dir_all(&self.0);
    }
}

const CONFIG: &str = "
ga:
  population: 10
  parents: 2
  offspring_per_parent: 5
  tests_per_team: 2
  generations: 3
  replications: 2
  checkpoint_every: 0
  validation_episodes: 4
";

fn sweep_dir(name: &str) -> TempDir {
    let dir = std::env::temp_dir().join(format!("mavteam-sweep-{name}-{}", std::process::id()));
    let _ = fs::remove_dir_all(&dir);
    fs::create_dir_all(dir.join("configs")).unwrap();
    // The paper's evolved team in a generated world, where it flies blind: validation counts crashes.
    let default = Path::new(env!("CARGO_MANIFEST_DIR")).join("../params/genomes/default.genome.json");
    fs::write(dir.join("configs/a.yaml"), format!("{CONFIG}  seed_genome: {}\nscenario:\n  world: random:3\n", default.display())).unwrap();
    fs::write(dir.join("configs/b.yaml"), format!("{CONFIG}fitness:\n  success_bonus: 100.0\n")).unwrap();
    fs::write(
        dir.join("manifest.yaml"),
        "out: results\ntasks:\n  - config: configs/a.yaml\n    seeds: [1, 2]\n    replications: [1]\n  - config: configs/b.yaml\n    seeds: [5]\n",
    )
    .unwrap();
    TempDir(dir)
}

fn path(p: &Path) -> String {
    p.display().to_string()
}

#[test]
fn the_emitted_slurm_array_runs_every_task_once_and_merge_gathers_them() {
    let t = sweep_dir("slurm");
    let manifest = t.0.join("manifest.yaml");
    let listed = ok(bin().arg("sweep").arg(&manifest).arg("--list"));
    assert_eq!(listed.lines().count(), 4, "a x 2 seeds x 1 replication + b x 1 seed x 2 replications:\n{listed}");
    assert!(listed.lines().all(|l| l.ends_with("to run")));

    let script = t.0.join("sweep.sbatch");
    ok(bin().arg("sweep").arg(&manifest).args(["--emit-slurm", &path(&script), "--concurrency", "3"]));
    let text = fs::read_to_string(&script).unwrap();
    assert!(text.contains("#SBATCH --array=0-3%3\n") && text.contains("#SBATCH --cpus-per-task=2\n"), "{text}");
    // Run the script itself once per array index, as Slurm would (its #SBATCH lines are comments).
    for index in 0..4 {
        let out = ok(Command::new("bash").arg(&script).env("SLURM_ARRAY_TASK_ID", index.to_string()).env("SLURM_CPUS_PER_TASK", "1"));
        assert!(out.starts_with(&format!("task {index} t-")) && out.trim_end().ends_with(" finished"), "{out}");
    }
    let again = ok(bin().arg("sweep").arg(&manifest).arg("--quiet"));
    assert_eq!(again.lines().filter(|l| l.ends_with("already finished: skipped")).count(), 4, "{again}");

    // Task 0 is `evolve --config a.yaml --seed 1 --replication 1` in its own folder: the same genome.
    let folders: Vec<String> = listed.lines().map(|l| l.split('\t').nth(1).unwrap().to_string()).collect();
    let plain = t.0.join("plain");
    let printed = ok(bin()
        .args(["evolve", "--quiet", "--no-timing", "--seed", "1", "--replication", "1", "--config"])
        .arg(t.0.join("configs/a.yaml"))
        .arg("--out")
        .arg(&plain));
    let task0 = t.0.join("results/tasks").join(&folders[0]);
    assert_eq!(fs::read(task0.join("rep_1/best.genome.json")).unwrap(), fs::read(plain.join("rep_1/best.genome.json")).unwrap());

    let merged = ok(bin().arg("merge").arg(&manifest));
    let out = t.0.join("results/merged");
    assert!(merged.contains("sweep.csv") && merged.contains("fig4_fitness.png"), "{merged}");
    let rows: Vec<SweepRow> = table::read(&out.join("sweep.csv")).unwrap();
    // Task 0's row carries the figures its plain run prints for replication 1.
    let printed: serde_json::Value = serde_json::from_str(&printed).unwrap();
    let rep = &printed["replications"][0];
    assert_eq!(rep["replication"], 1, "{printed}");
    let figure = |k: &str| rep[k].as_f64().unwrap();
    assert_eq!(
        (rows[0].figures.final_fitness, rows[0].figures.validation_success_rate, rows[0].figures.validation_fitness),
        (figure("final_fitness"), figure("validation_success_rate"), figure("validation_fitness"))
    );
    assert_eq!(rows[0].figures.validation_crashed_pct, Some(figure("validation_crashed_pct")));
    assert!(figure("validation_crashed_pct") > 0.0, "MAVs crash in the generated world: {printed}");
    let keys: Vec<(usize, String, u64, u32)> = rows.iter().map(|r| (r.task, r.config.clone(), r.seed, r.replication)).collect();
    assert_eq!(
        keys,
        [(0, "configs/a.yaml".into(), 1, 1), (1, "configs/a.yaml".into(), 2, 1), (2, "configs/b.yaml".into(), 5, 0), (3, "configs/b.yaml".into(), 5, 1)]
    );
    // Per config, each generation is the mean over its tasks.
    let a: Vec<SummaryRow> = table::read(&out.join("0-a/summary.csv")).unwrap();
    let s0 = mavteam_evolver::run::read_stats(&task0.join("rep_1/stats.csv")).unwrap();
    let s1 = mavteam_evolver::run::read_stats(&t.0.join("results/tasks").join(&folders[1]).join("rep_1/stats.csv")).unwrap();
    assert_eq!((a.len(), a[2].replications), (3, 2));
    assert_eq!(a[2].figures.fitness_mean, (s0[2].figures.fitness_mean + s1[2].figures.fitness_mean) / 2.0);
    assert!(out.join("1-b/plots/fig7_success.png").exists());
}

#[test]
fn parallel_lines_and_bad_manifests_say_what_is_wrong() {
    let t = sweep_dir("bad");
    let manifest = t.0.join("manifest.yaml");
    let line = ok(bin().arg("sweep").arg(&manifest).args(["--emit-parallel", "--concurrency", "2"]));
    assert!(line.starts_with("parallel --jobs 2 '") && line.trim_end().ends_with("--task {} --quiet ::: 0 1 2 3"), "{line}");
    let fail = |text: &str| {
        fs::write(&manifest, text).unwrap();
        let out = bin().arg("sweep").arg(&manifest).arg("--list").output().unwrap();
        assert!(!out.status.success());
        String::from_utf8_lossy(&out.stderr).into_owned()
    };
    assert!(fail("out: r\ntasks:\n  - config: configs/a.yaml\n    seed: [1]\n").contains("seed"));
    assert!(fail("out: r\ntasks:\n  - config: configs/a.yaml\n    replications: [2]\n").contains("tasks[0].replications: 2 is not below ga.replications (2)"));
    assert!(fail("out: r\ntasks:\n  - config: configs/a.yaml\n    seeds: [1, 1]\n").contains("is task 0 again"));
    assert!(fail("out: r\ntasks:\n  - config: configs/none.yaml\n").contains("tasks[0].config"));
    let unfinished = bin().arg("merge").arg(t.0.join("manifest.yaml")).output().unwrap();
    assert!(!unfinished.status.success());
    fs::write(&manifest, "out: r\ntasks:\n  - config: configs/a.yaml\n").unwrap();
    let out = bin().arg("merge").arg(&manifest).output().unwrap();
    assert!(String::from_utf8_lossy(&out.stderr).contains("tasks [0, 1] of"), "{}", String::from_utf8_lossy(&out.stderr));
}
