//! `nav render --html`: one episode as a self-contained HTML page (no network access, no
//! external script): the layout, the robot's track, the movers, and for the step a time slider
//! selects, the lidar scan, the local map the policy saw (each channel, as a PNG) and the
//! Q-values of the actions, or for a soft actor-critic's actor its distribution over commands. The page's script is `viewer.html`; the episode is a JSON object
//! inserted into it.

use std::io::Cursor;

use anyhow::{Context, Result};
use base64::Engine as _;
use nav_sim::{Environment, NavEnv, Scenario};
use serde::Serialize;

/// The static part of the page: the layout and what every frame refers to.
#[derive(Debug, Serialize)]
pub struct Episode {
    /// Heading line: method, scenario, seed, outcome.
    pub title: String,
    /// Layout size, metres.
    pub width: f64,
    /// Layout height, metres.
    pub height: f64,
    /// Static boxes, `[x_min, y_min, x_max, y_max]`, metres.
    pub rects: Vec<[f64; 4]>,
    /// Static discs, `[x, y, r]`, metres.
    pub discs: Vec<[f64; 3]>,
    /// Vehicle lanes, `[x0, y0, x1, y1]`, metres.
    pub lanes: Vec<[f64; 4]>,
    /// Start pose, metres and radians.
    pub start: [f64; 3],
    /// Goal, metres.
    pub goal: [f64; 2],
    /// Success radius, metres.
    pub goal_radius: f64,
    /// Robot radius, metres.
    pub robot_radius: f64,
    /// Pedestrian radii, metres, in the frames' order.
    pub ped_radius: Vec<f64>,
    /// Vehicle half extents (along, across), metres, in the frames' order.
    pub veh_half: Vec<[f64; 2]>,
    /// Local-map channel names, in tensor order (left to right in each frame's `map`).
    pub channels: Vec<String>,
    /// Local-map side, cells, and cell size, metres.
    pub map_size: usize,
    /// Local-map cell size, metres.
    pub map_resolution: f64,
    /// The (v, ω) of each discrete action, m/s and rad/s.
    pub actions: Vec<[f64; 2]>,
    /// The robot's limits v_max (m/s) and ω_max (rad/s): the axes of an action distribution.
    pub limits: [f64; 2],
    /// Lidar: the first beam's angle and the increment (robot frame, radians), range (m).
    pub lidar: [f64; 3],
    /// Control period, seconds.
    pub dt: f64,
    /// One per step, plus the state after the reset (frame 0).
    pub frames: Vec<Frame>,
}

/// The state at one step and the decision taken there.
#[derive(Debug, Serialize)]
pub struct Frame {
    /// Simulated time, seconds.
    pub t: f64,
    /// Robot pose x, y (m), heading (rad).
    pub pose: [f64; 3],
    /// Measured v (m/s) and ω (rad/s).
    pub vel: [f64; 2],
    /// Pedestrian centres, metres.
    pub peds: Vec<[f64; 2]>,
    /// Vehicle centres and headings, metres and radians.
    pub vehs: Vec<[f64; 3]>,
    /// Lidar ranges, metres, rounded to centimetres.
    pub scan: Vec<f32>,
    /// The local map, channels side by side, as a grey PNG data URL (row 0 at the bottom).
    pub map: String,
    /// The low-dimensional state the policy saw.
    pub aux: Vec<f32>,
    /// The Q-values of the network at this observation (`--method dqn` only).
    pub q: Option<Vec<f32>>,
    /// A soft actor-critic's action distribution at this observation (its actor only).
    pub dist: Option<ActionDist>,
    /// The discrete action executed (after the safety filter), when the method has one.
    pub action: Option<usize>,
    /// The command executed from this frame, (v, ω).
    pub command: Option<[f64; 2]>,
    /// Reward of the step from this frame to the next.
    pub reward: Option<f64>,
    /// Clearance after the step into this frame, metres (none at frame 0).
    pub d_obs: Option<f64>,
    /// The episode's end at this frame.
    pub event: Option<String>,
}

/// A soft actor-critic's squashed Gaussian over commands at one observation.
#[derive(Debug, Serialize)]
pub struct ActionDist {
    /// The mean command, tanh(μ) scaled to the robot's limits: v m/s, ω rad/s (what the actor
    /// executes before the shield).
    pub mean: [f64; 2],
    /// The Gaussian's standard deviations σ before the squash, for v and ω (unitless).
    pub std: [f32; 2],
    /// Commands drawn from the distribution with a fixed noise set (the same at every frame),
    /// (v m/s, ω rad/s), rounded to thousandths.
    pub samples: Vec<[f64; 2]>,
}

/// Samples drawn per frame for [`ActionDist::samples`].
const DIST_SAMPLES: usize = 48;

/// The `i`-th point of the van der Corput sequence in base `b`, in (0, 1).
fn radical_inverse(mut i: usize, b: usize) -> f64 {
    let (mut f, mut r) = (1.0, 0.0);
    while i > 0 {
        f /= b as f64;
        r += f * (i % b) as f64;
        i /= b;
    }
    r
}

/// The distribution of an actor's `head` (means, then log σ, as `nav_agents::Sac`'s actor
/// outputs them) under `scale`: standard-normal noise pairs from a Halton set (bases 2 and 3)
/// through Box-Muller, so the picture of a frame depends on the network alone.
pub fn action_dist(head: &[f32], scale: &nav_agents::ActionScale) -> ActionDist {
    const D: usize = nav_agents::ACTION_DIM;
    let (mu, log_std) = (&head[..D], &head[D..2 * D]);
    let mut y = [0.0f32; D];
    nav_cnn::squash::mean_action(mu, &mut y);
    let (v, w) = scale.command(&y);
    let round = |x: f64| (x * 1000.0).round() / 1000.0;
    let samples = (1..=DIST_SAMPLES)
        .map(|i| {
            let (u1, u2) = (radical_inverse(i, 2), radical_inverse(i, 3));
            let r = (-2.0 * u1.ln()).sqrt();
            let th = std::f64::consts::TAU * u2;
            let eps = [(r * th.cos()) as f32, (r * th.sin()) as f32];
            nav_cnn::squash::sample(mu, log_std, &eps, &mut y);
            let (sv, sw) = scale.command(&y);
            [round(sv), round(sw)]
        })
        .collect();
    let sd = |l: f32| {
        l.clamp(nav_cnn::squash::LOG_STD_MIN, nav_cnn::squash::LOG_STD_MAX)
            .exp()
    };
    ActionDist {
        mean: [v, w],
        std: [sd(log_std[0]), sd(log_std[1])],
        samples,
    }
}

/// The static part of the page from the scenario after reset.
pub fn episode(
    title: String,
    sc: &Scenario,
    env: &NavEnv,
    local: &nav_grid::LocalMapConfig,
) -> Episode {
    let cfg = env.config();
    let world = env.world();
    let geom = env.scan().geometry;
    Episode {
        title,
        width: sc.layout.width,
        height: sc.layout.height,
        rects: sc
            .layout
            .rects
            .iter()
            .map(|r| [r.min[0], r.min[1], r.max[0], r.max[1]])
            .collect(),
        discs: sc
            .layout
            .discs
            .iter()
            .map(|d| [d.c[0], d.c[1], d.r])
            .collect(),
        lanes: sc.lanes.clone(),
        start: sc.start,
        goal: sc.goal,
        goal_radius: sc.goal_radius.unwrap_or(cfg.episode.goal_radius),
        robot_radius: cfg.robot.radius,
        ped_radius: world
            .map(|w| w.pedestrians.iter().map(|p| p.radius).collect())
            .unwrap_or_default(),
        veh_half: world
            .map(|w| w.vehicles.iter().map(|v| v.shape.half).collect())
            .unwrap_or_default(),
        channels: local
            .channels
            .iter()
            .map(|c| {
                serde_json::to_value(c)
                    .ok()
                    .and_then(|v| v.as_str().map(str::to_string))
                    .unwrap_or_else(|| format!("{c:?}"))
            })
            .collect(),
        map_size: local.size,
        map_resolution: local.resolution as f64,
        actions: (0..env.num_actions())
            .map(|a| {
                let (v, w) = cfg.action(a);
                [v, w]
            })
            .collect(),
        limits: [cfg.robot.v_max, cfg.robot.omega_max],
        lidar: [
            geom.angle_min() as f64,
            geom.angle_increment() as f64,
            geom.range_max as f64,
        ],
        dt: cfg.episode.dt,
        frames: Vec::new(),
    }
}

/// The observable state of `env` now, as a frame without a decision.
pub fn frame(env: &NavEnv, map_size: usize) -> Result<Frame> {
    let world = env.world().context("world after reset")?;
    let robot = env.robot().context("robot after reset")?;
    Ok(Frame {
        t: env.time(),
        pose: robot.pose,
        vel: [robot.v, robot.omega],
        peds: world.pedestrians.iter().map(|p| p.pos).collect(),
        vehs: world
            .vehicles
            .iter()
            .map(|v| [v.shape.c[0], v.shape.c[1], v.shape.theta])
            .collect(),
        scan: env
            .scan()
            .ranges
            .iter()
            .map(|r| (r * 100.0).round() / 100.0)
            .collect(),
        map: map_png(env.obs_map(), map_size)?,
        aux: env.obs_aux().to_vec(),
        q: None,
        dist: None,
        action: None,
        command: None,
        reward: None,
        d_obs: None,
        event: None,
    })
}

/// The `C x S x S` local map as one grey `C·S x S` PNG data URL, channel `c` in columns
/// `c·S..(c+1)·S`, the tensor's row 0 at the image's bottom.
fn map_png(map: &[f32], s: usize) -> Result<String> {
    let c = map.len() / (s * s);
    let mut img = image::GrayImage::new((c * s) as u32, s as u32);
    for ch in 0..c {
        for r in 0..s {
            for col in 0..s {
                let v = map[(ch * s + r) * s + col].clamp(0.0, 1.0);
                img.put_pixel(
                    (ch * s + col) as u32,
                    (s - 1 - r) as u32,
                    image::Luma([(v * 255.0).round() as u8]),
                );
            }
        }
    }
    let mut bytes = Cursor::new(Vec::new());
    img.write_to(&mut bytes, image::ImageFormat::Png)
        .context("encoding the local map as PNG")?;
    Ok(format!(
        "data:image/png;base64,{}",
        base64::engine::general_purpose::STANDARD.encode(bytes.into_inner())
    ))
}

/// The page: `viewer.html` with the episode inserted.
pub fn page(ep: &Episode) -> Result<String> {
    let json = serde_json::to_string(ep).context("serialising the episode")?;
    // `</` cannot end the script element early once escaped.
    let json = json.replace("</", "<\\/");
    let title = ep
        .title
        .replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;");
    Ok(include_str!("viewer.html")
        .replace("{{TITLE}}", &title)
        .replace("{{EPISODE}}", &json))
}
