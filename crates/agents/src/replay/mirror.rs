//! Mirror augmentation (`train.mirror_probability`): a sampled transition reflected across
//! the robot's heading. The local map is robot-centred with rows along y, so the reflection
//! flips each plane's rows; the bearing's sine and the commanded ω change sign
//! ([`nav_sim::AUX_MIRROR_SIGN`]); the action becomes the one with the same v and the opposite
//! ω. The simulator's physics, the lidar's beam set and the reward are all symmetric under the
//! reflection, so the mirrored transition is another one the world could have produced.

use nav_grid::LocalMapConfig;
use nav_sim::{AUX_LEN, AUX_MIRROR_SIGN, SimConfig};

use super::SampledBatch;
use crate::error::{Result, cfg_err};

/// The reflection of a configuration's observations and actions.
#[derive(Debug, Clone)]
pub struct Mirror {
    size: usize,
    channels: usize,
    /// `action[a]`: the index of the action mirroring `a`.
    action: Vec<usize>,
}

impl Mirror {
    /// The reflection for `sim.actions` and `local_map`; an error naming
    /// `sim.actions.angular` when an action has no mirror (an ω without its opposite).
    pub fn new(sim: &SimConfig, local_map: &LocalMapConfig) -> Result<Self> {
        let n = sim.num_actions();
        let mut action = Vec::with_capacity(n);
        for a in 0..n {
            let (v, w) = sim.action(a);
            let m = (0..n).find(|&b| {
                let (vb, wb) = sim.action(b);
                vb == v && wb == -w
            });
            match m {
                Some(b) => action.push(b),
                None => {
                    return Err(cfg_err(
                        "sim.actions.angular",
                        format!(
                            "ω = {w} rad/s has no opposite in the action set, so \
                             train.mirror_probability cannot mirror it"
                        ),
                    ));
                }
            }
        }
        Ok(Self {
            size: local_map.size,
            channels: local_map.channels.len(),
            action,
        })
    }

    /// The index of the action mirroring `a`.
    pub fn action(&self, a: usize) -> usize {
        self.action[a]
    }

    /// Flips the rows of every plane of one observation (`channels x size x size` values).
    pub fn flip_map(&self, map: &mut [f32]) {
        let s = self.size;
        for plane in map.chunks_exact_mut(s * s).take(self.channels) {
            for r in 0..s / 2 {
                let (top, bottom) = plane.split_at_mut((s - 1 - r) * s);
                top[r * s..(r + 1) * s].swap_with_slice(&mut bottom[..s]);
            }
        }
    }

    /// Mirrors row `row` of `batch` in place: both observations, both states and the action.
    pub fn apply(&self, batch: &mut SampledBatch, row: usize) {
        let len = self.channels * self.size * self.size;
        self.flip_map(&mut batch.obs[row * len..(row + 1) * len]);
        self.flip_map(&mut batch.next_obs[row * len..(row + 1) * len]);
        for aux in [&mut batch.obs_aux, &mut batch.next_aux] {
            if aux.len() >= (row + 1) * AUX_LEN {
                for (x, s) in aux[row * AUX_LEN..(row + 1) * AUX_LEN]
                    .iter_mut()
                    .zip(AUX_MIRROR_SIGN)
                {
                    *x *= s;
                }
            }
        }
        batch.actions[row] = self.action[batch.actions[row]];
        if let Some(m) = batch.unsafe_actions.get_mut(row) {
            *m = self.mask(*m);
        }
        // A continuous action's ω changes sign (its v does not).
        if let Some(w) = batch.commands.get_mut(2 * row + 1) {
            *w = -*w;
        }
    }

    /// A set of actions (bit `a` for action `a`) mapped to the set of their mirrors.
    pub fn mask(&self, m: u64) -> u64 {
        let mut out = 0u64;
        for (a, &b) in self.action.iter().enumerate().take(64) {
            if b < 64 && m & (1 << a) != 0 {
                out |= 1 << b;
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mirror() -> Mirror {
        Mirror::new(&SimConfig::default(), &LocalMapConfig::default()).unwrap()
    }

    #[test]
    fn actions_mirror_to_the_opposite_turn_and_back() {
        let sim = SimConfig::default();
        let m = mirror();
        for a in 0..sim.num_actions() {
            let (v, w) = sim.action(a);
            assert_eq!(sim.action(m.action(a)), (v, -w));
            assert_eq!(m.action(m.action(a)), a);
        }
        let mut lopsided = SimConfig::default();
        lopsided.actions.angular = vec![-1.0, 0.0, 0.5];
        let e = Mirror::new(&lopsided, &LocalMapConfig::default())
            .unwrap_err()
            .to_string();
        assert!(e.contains("sim.actions.angular"), "{e}");
    }

    #[test]
    fn a_set_of_actions_mirrors_action_by_action() {
        let sim = SimConfig::default();
        let m = mirror();
        for a in 0..sim.num_actions() {
            assert_eq!(m.mask(1 << a), 1 << m.action(a));
        }
        let set = (1 << 0) | (1 << 6) | (1 << 14);
        let want = (1 << m.action(0)) | (1 << m.action(6)) | (1 << m.action(14));
        assert_eq!(m.mask(set), want);
        assert_eq!(m.mask(m.mask(set)), set);
        assert_eq!(m.mask(0), 0);
    }

    #[test]
    fn a_flipped_map_has_its_rows_reversed_and_flips_back() {
        let m = mirror();
        let cfg = LocalMapConfig::default();
        let s = cfg.size;
        let orig: Vec<f32> = (0..cfg.len()).map(|i| i as f32).collect();
        let mut x = orig.clone();
        m.flip_map(&mut x);
        for k in 0..cfg.channels.len() {
            for r in 0..s {
                for c in 0..s {
                    assert_eq!(
                        x[k * s * s + r * s + c],
                        orig[k * s * s + (s - 1 - r) * s + c]
                    );
                }
            }
        }
        m.flip_map(&mut x);
        assert_eq!(x, orig);
    }

    #[test]
    fn a_mirrored_row_negates_the_bearing_sine_and_omega_only() {
        let m = mirror();
        let len = LocalMapConfig::default().len();
        let mut b = SampledBatch {
            obs: vec![0.0; 2 * len],
            obs_aux: vec![0.5, 0.6, 0.8, 0.4, 0.25, 1.0, 1.0, 1.0, 1.0, 1.0],
            next_obs: vec![0.0; 2 * len],
            next_aux: vec![0.4, 0.6, -0.8, 0.5, -0.5, 1.0, 1.0, 1.0, 1.0, 1.0],
            actions: vec![1, 7],
            commands: vec![0.5, 0.25, -0.5, 1.0],
            rewards: vec![1.0, 2.0],
            terminated: vec![false, true],
            truncated: vec![false, false],
            unsafe_actions: vec![1 << 1, 1 << 7],
            discount: vec![0.9, 0.0],
        };
        b.obs[0] = 1.0; // row 0, column 0 of the first plane
        m.apply(&mut b, 0);
        assert_eq!(&b.obs_aux[..5], &[0.5, 0.6, -0.8, 0.4, -0.25]);
        assert_eq!(&b.next_aux[..5], &[0.4, 0.6, 0.8, 0.5, 0.5]);
        assert_eq!(b.actions, vec![3, 7]);
        assert_eq!(b.commands, vec![0.5, -0.25, -0.5, 1.0]);
        assert_eq!(b.unsafe_actions, vec![1 << 3, 1 << 7]);
        let s = LocalMapConfig::default().size;
        assert_eq!(b.obs[(s - 1) * s], 1.0);
        assert_eq!(b.obs[0], 0.0);
        // The other row is untouched.
        assert_eq!(&b.obs_aux[5..], &[1.0; 5]);
        assert_eq!((b.rewards[0], b.discount[0]), (1.0, 0.9));
    }
}
