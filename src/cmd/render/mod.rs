//! `nav render`: one episode of a policy drawn as SVG (or PNG): the layout, the moving
//! obstacles' tracks, the robot's path coloured by |ω| or speed, start and goal; with `--html`
//! an interactive episode viewer ([`html`]).

mod html;

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::{Args, ValueEnum};
use nav_sim::{Environment, Event, NavEnv, Policy};

use crate::cmd::eval::{MethodArg, policy_factory, write_atomic};
use crate::config::Config;

/// What colours the robot's path.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ColourBy {
    /// |ω| of the command, 0 to ω_max.
    Omega,
    /// Measured speed, 0 to v_max.
    Speed,
}

/// `nav render` arguments.
#[derive(Debug, Args)]
pub struct RenderArgs {
    /// Controller.
    #[arg(long, value_enum, default_value_t = MethodArg::Dqn)]
    pub method: MethodArg,
    /// Trained policy checkpoint, for `--method dqn`.
    #[arg(long)]
    pub policy: Option<PathBuf>,
    /// Scenario family (or family TOML / map file).
    #[arg(long, default_value = "warehouse")]
    pub scenario: String,
    /// Scenario seed (the warehouse test layouts are 400..500).
    #[arg(long, default_value_t = 400)]
    pub seed: u64,
    /// Output file: `.svg` or `.png`, or `.html` (the episode viewer, also chosen by `--html`).
    #[arg(long)]
    pub out: PathBuf,
    /// Write the episode viewer: an HTML page with a time slider over the layout, the robot,
    /// the movers, the lidar, the local map the policy saw and its Q-values (`--out` must end
    /// in `.html`).
    #[arg(long)]
    pub html: bool,
    /// Path colouring.
    #[arg(long, value_enum, default_value_t = ColourBy::Omega)]
    pub colour_by: ColourBy,
    /// Also write the episode as a ROS 2 bag (MCAP, rosbag2's storage): scan, odometry,
    /// commands, TF, map, goal, people and vehicles as markers, the local map as an image.
    #[arg(long, value_name = "FILE.mcap")]
    pub mcap: Option<PathBuf>,
}

/// Blue (0) to red (1).
fn ramp(t: f64) -> [u8; 3] {
    let t = t.clamp(0.0, 1.0);
    [
        (40.0 + 215.0 * t) as u8,
        (80.0 + 60.0 * (1.0 - (2.0 * t - 1.0).abs())) as u8,
        (230.0 * (1.0 - t)) as u8,
    ]
}

fn hex(c: [u8; 3]) -> String {
    format!("#{:02x}{:02x}{:02x}", c[0], c[1], c[2])
}

fn outcome_name(e: Event) -> &'static str {
    match e {
        Event::Success => "success",
        Event::Collision => "collision",
        Event::Timeout => "timeout",
    }
}

/// Runs `nav render`.
pub fn run(args: RenderArgs, cfg: &Config) -> Result<()> {
    let ext = args
        .out
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    let html = args.html || ext == "html";
    if html && ext != "html" {
        return Err(crate::bad_input(format!(
            "{}: with --html the output must end in .html",
            args.out.display()
        )));
    }
    if !matches!(ext.as_str(), "svg" | "png" | "html") {
        return Err(crate::bad_input(format!(
            "{}: the output must end in .svg, .png or .html",
            args.out.display()
        )));
    }
    let spec = crate::cmd::scenario::load(&args.scenario)?;
    // The viewer shows the Q-values, or a soft actor-critic's action distribution: a second
    // copy of the network, read beside the policy's.
    let (mut qnet, mut actor) = match (html, args.method, args.policy.as_deref()) {
        (true, MethodArg::Dqn, Some(p)) => {
            let ck =
                nav_cnn::checkpoint::load(p).with_context(|| format!("loading {}", p.display()))?;
            if nav_agents::is_sac_actor(&ck.metadata) {
                (None, Some(ck.network))
            } else {
                (Some(ck.network), None)
            }
        }
        _ => (None, None),
    };
    let scale = nav_agents::ActionScale::for_robot(&cfg.sim);
    let factory = policy_factory(args.method.into(), args.policy.as_deref(), cfg)?;
    let mut policy = factory()?;
    let mut env = NavEnv::new(cfg.sim.clone(), spec, cfg.lidar, cfg.local_map.clone())?;
    env.reset(args.seed)?;
    policy.reset(&env)?;
    let sc = env.scenario().context("scenario after reset")?.clone();
    let track = |env: &NavEnv| -> Vec<[f64; 2]> {
        env.world()
            .map(|w| {
                w.pedestrians
                    .iter()
                    .map(|p| p.pos)
                    .chain(w.vehicles.iter().map(|v| v.shape.c))
                    .collect()
            })
            .unwrap_or_default()
    };
    let mut movers: Vec<Vec<[f64; 2]>> = track(&env).into_iter().map(|p| vec![p]).collect();
    let mut clearances: Vec<f64> = Vec::new();
    let mut path = vec![(sc.start[0], sc.start[1], 0.0f64, 0.0f64)];
    let mut viewer = html.then(|| {
        html::episode(
            format!("{} on {} seed {}", policy.name(), args.scenario, args.seed),
            &sc,
            &env,
            &cfg.local_map,
        )
    });
    let mut bag = match &args.mcap {
        Some(p) => Some(nav_ros2::bag::EpisodeBag::start(
            p,
            &env,
            cfg.local_map.channels.len(),
            cfg.local_map.size,
        )?),
        None => None,
    };
    let event = loop {
        if let Some(b) = bag.as_mut() {
            b.record_state(&env)?;
        }
        let t_state = env.time();
        let mut frame = match viewer {
            Some(_) => Some(html::frame(&env, cfg.local_map.size)?),
            None => None,
        };
        if let (Some(f), Some(net)) = (frame.as_mut(), qnet.as_mut()) {
            f.q = Some(net.infer(env.obs_map(), env.obs_aux(), 1).to_vec());
        }
        if let (Some(f), Some(net)) = (frame.as_mut(), actor.as_mut()) {
            let head = net.infer(env.obs_map(), env.obs_aux(), 1);
            f.dist = Some(html::action_dist(head, &scale));
        }
        // The same stepping as the episode runner: a continuous command when the policy has one.
        let (st, action) = match policy.command(&env) {
            Some((v, w)) => (env.step_command(v, w), None),
            None => {
                let a = policy.act(&env);
                (env.step(a), Some(a))
            }
        };
        if let Some(b) = bag.as_mut() {
            b.record_command(t_state, st.info.command)?;
        }
        if let (Some(ep), Some(mut f)) = (viewer.as_mut(), frame) {
            f.action = action;
            f.command = Some([st.info.command.0, st.info.command.1]);
            f.reward = Some(st.reward);
            ep.frames.push(f);
        }
        path.push((
            st.info.pose[0],
            st.info.pose[1],
            st.info.command.1.abs(),
            st.info.v,
        ));
        clearances.push(st.info.d_obs);
        for (m, p) in movers.iter_mut().zip(track(&env)) {
            m.push(p);
        }
        if let Some(e) = st.info.event {
            if let Some(ep) = viewer.as_mut() {
                let mut last = html::frame(&env, cfg.local_map.size)?;
                last.event = Some(outcome_name(e).to_string());
                ep.frames.push(last);
            }
            break (e, st.info.t);
        }
    };
    if let Some(mut b) = bag {
        b.record_state(&env)?;
        let p = b.finish()?;
        println!("wrote {}", p.display());
    }
    // Each frame's clearance is the one measured on arriving there.
    if let Some(ep) = viewer.as_mut() {
        for (f, d) in ep.frames.iter_mut().skip(1).zip(&clearances) {
            f.d_obs = Some(*d);
        }
    }
    let (w, h) = (sc.layout.width, sc.layout.height);
    let s = 30.0; // pixels per metre
    let (wp, hp) = (w * s, h * s);
    let tx = |x: f64| x * s;
    let ty = |y: f64| hp - y * s;
    let mut svg = String::new();
    writeln!(
        svg,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{wp:.0}" height="{:.0}" viewBox="0 0 {wp:.0} {:.0}">"#,
        hp + 40.0,
        hp + 40.0
    )?;
    writeln!(svg, r#"<rect width="100%" height="100%" fill="white"/>"#)?;
    for l in &sc.lanes {
        writeln!(
            svg,
            r##"<line x1="{:.1}" y1="{:.1}" x2="{:.1}" y2="{:.1}" stroke="#cccccc" stroke-width="{:.1}"/>"##,
            tx(l[0]),
            ty(l[1]),
            tx(l[2]),
            ty(l[3]),
            0.3 * s
        )?;
    }
    for r in &sc.layout.rects {
        writeln!(
            svg,
            r##"<rect x="{:.1}" y="{:.1}" width="{:.1}" height="{:.1}" fill="#333333"/>"##,
            tx(r.min[0]),
            ty(r.max[1]),
            (r.max[0] - r.min[0]) * s,
            (r.max[1] - r.min[1]) * s
        )?;
    }
    for d in &sc.layout.discs {
        writeln!(
            svg,
            r##"<circle cx="{:.1}" cy="{:.1}" r="{:.2}" fill="#333333"/>"##,
            tx(d.c[0]),
            ty(d.c[1]),
            d.r * s
        )?;
    }
    for m in &movers {
        let pts: Vec<String> = m
            .iter()
            .map(|p| format!("{:.1},{:.1}", tx(p[0]), ty(p[1])))
            .collect();
        writeln!(
            svg,
            r##"<polyline points="{}" fill="none" stroke="#f08c14" stroke-opacity="0.6" stroke-width="1.5"/>"##,
            pts.join(" ")
        )?;
        if let Some(p) = m.last() {
            writeln!(
                svg,
                r##"<circle cx="{:.1}" cy="{:.1}" r="{:.1}" fill="#f08c14"/>"##,
                tx(p[0]),
                ty(p[1]),
                0.25 * s
            )?;
        }
    }
    let (max_w, max_v) = (cfg.sim.robot.omega_max, cfg.sim.robot.v_max);
    for seg in path.windows(2) {
        let t = match args.colour_by {
            ColourBy::Omega => seg[1].2 / max_w,
            ColourBy::Speed => seg[1].3 / max_v,
        };
        writeln!(
            svg,
            r#"<line x1="{:.1}" y1="{:.1}" x2="{:.1}" y2="{:.1}" stroke="{}" stroke-width="3" stroke-linecap="round"/>"#,
            tx(seg[0].0),
            ty(seg[0].1),
            tx(seg[1].0),
            ty(seg[1].1),
            hex(ramp(t))
        )?;
    }
    let r = cfg.sim.robot.radius * s;
    writeln!(
        svg,
        r##"<circle cx="{:.1}" cy="{:.1}" r="{r:.1}" fill="#14aa3c"/>"##,
        tx(sc.start[0]),
        ty(sc.start[1])
    )?;
    writeln!(
        svg,
        r##"<circle cx="{:.1}" cy="{:.1}" r="{:.1}" fill="none" stroke="#dc2828" stroke-width="3"/>"##,
        tx(sc.goal[0]),
        ty(sc.goal[1]),
        cfg.sim.episode.goal_radius * s
    )?;
    if let Some(p) = path.last() {
        writeln!(
            svg,
            r##"<circle cx="{:.1}" cy="{:.1}" r="{r:.1}" fill="none" stroke="#000000" stroke-width="2"/>"##,
            tx(p.0),
            ty(p.1)
        )?;
    }
    let outcome = outcome_name(event.0);
    let length: f64 = path
        .windows(2)
        .map(|p| (p[1].0 - p[0].0).hypot(p[1].1 - p[0].1))
        .sum();
    let label = match args.colour_by {
        ColourBy::Omega => format!("path colour: |omega| 0 (blue) to {max_w} rad/s (red)"),
        ColourBy::Speed => format!("path colour: speed 0 (blue) to {max_v} m/s (red)"),
    };
    writeln!(
        svg,
        r#"<text x="8" y="{:.0}" font-family="sans-serif" font-size="16">{} on {} seed {}: {outcome} after {:.1} s, path {length:.2} m (shortest {:.2} m); {label}</text>"#,
        hp + 26.0,
        policy.name(),
        args.scenario,
        args.seed,
        event.1,
        sc.shortest_path
    )?;
    writeln!(svg, "</svg>")?;
    match ext.as_str() {
        "html" => {
            let ep = viewer.as_mut().context("viewer frames")?;
            ep.title = format!(
                "{}: {outcome} after {:.1} s, path {length:.2} m (shortest {:.2} m)",
                ep.title, event.1, sc.shortest_path
            );
            write_atomic(&args.out, html::page(ep)?.as_bytes())?
        }
        "svg" => write_atomic(&args.out, svg.as_bytes())?,
        "png" => {
            let world = env.world().context("world after the episode")?;
            let mut img = crate::cmd::scenario::render(&sc, world, cfg.sim.robot.radius);
            let ppm = 20.0;
            let hpx = img.height() as i64;
            // The movers' tracks, light orange, under the robot's path.
            for m in &movers {
                for p in m {
                    let (px, py) = ((p[0] * ppm) as i64, hpx - 1 - (p[1] * ppm) as i64);
                    if px >= 0 && py >= 0 && (px as u32) < img.width() && (py as u32) < img.height()
                    {
                        img.put_pixel(px as u32, py as u32, image::Rgb([250, 190, 120]));
                    }
                }
            }
            for seg in path.windows(2) {
                let t = match args.colour_by {
                    ColourBy::Omega => seg[1].2 / max_w,
                    ColourBy::Speed => seg[1].3 / max_v,
                };
                let n = ((seg[1].0 - seg[0].0).hypot(seg[1].1 - seg[0].1) * ppm * 2.0)
                    .ceil()
                    .max(1.0) as usize;
                for k in 0..=n {
                    let f = k as f64 / n as f64;
                    let (x, y) = (
                        seg[0].0 + f * (seg[1].0 - seg[0].0),
                        seg[0].1 + f * (seg[1].1 - seg[0].1),
                    );
                    let (px, py) = ((x * ppm) as i64, hpx - 1 - (y * ppm) as i64);
                    for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                        let (qx, qy) = (px + dx, py + dy);
                        if qx >= 0
                            && qy >= 0
                            && (qx as u32) < img.width()
                            && (qy as u32) < img.height()
                        {
                            img.put_pixel(qx as u32, qy as u32, image::Rgb(ramp(t)));
                        }
                    }
                }
            }
            img.save(&args.out)
                .with_context(|| format!("writing {}", args.out.display()))?;
        }
        _ => {
            return Err(crate::bad_input(format!(
                "{}: the output must end in .svg, .png or .html",
                args.out.display()
            )));
        }
    }
    println!(
        "{} on {} seed {}: {outcome} after {:.1} s, {} steps, path {length:.2} m -> {}",
        policy.name(),
        args.scenario,
        args.seed,
        event.1,
        path.len() - 1,
        args.out.display()
    );
    Ok(())
}
