//! Evaluates one method on the first test layouts of a family with the experiments' metrics
//! (SR, CR, APL, SPL and planning latency with 95 % intervals), as one unit of `nav compare`.
//!
//! `cargo run --release -p nav-experiments --example one_unit -- [astar|dwa|random|stand] [FAMILY] [N]`
//! (default: astar warehouse 10).

use nav_experiments::config::Config;
use nav_experiments::eval::{Method, measure, run_method};
use nav_sim::{ScenarioSpec, Subset};

fn run() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let method = match args.next().as_deref().unwrap_or("astar") {
        "astar" => Method::Astar,
        "dwa" => Method::Dwa,
        "random" => Method::Random,
        "stand" => Method::Stand,
        other => {
            return Err(format!("unknown method `{other}` (astar, dwa, random, stand)").into());
        }
    };
    let family = args.next().unwrap_or_else(|| "warehouse".into());
    let n: usize = args.next().map_or(Ok(10), |n| n.parse())?;
    let cfg = Config::embedded_default()?;
    let spec = ScenarioSpec::load(&family)?;
    let seeds: Vec<u64> = spec.split.seeds(Subset::Test).take(n).collect();
    let recs = run_method(method, None, &cfg, &spec, &seeds)?;
    let (_, s) = measure(&recs, &cfg);
    // APL is over successful episodes only: undefined when none succeeded.
    let apl = if s.apl.n > 0 {
        format!("{:.2} m", s.apl.mean)
    } else {
        "undefined (no success)".into()
    };
    println!(
        "{} on {family}, {} test layouts: SR {:.1} ± {:.1} %, CR {:.1} %, APL {apl}, SPL {:.3}, PL {:.3} ms mean",
        method.name(),
        s.n,
        100.0 * s.sr.mean,
        100.0 * s.sr.ci95,
        100.0 * s.cr.mean,
        s.spl.mean,
        s.pl_ms.mean
    );
    Ok(())
}

fn main() {
    if let Err(e) = run() {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}
