//! WIMP's inputs on the host: a sample as one scene in WIMP's frame
//! ([`WimpScene`], with its centerlines and training augmentation) and a batch
//! of scenes packed into rows (the encoder's positions and masks, the packed
//! centerlines, the dense scene graph).

use burn::tensor::{Device, Tensor};
use common::SplitMix64;
use prep::Sample;

use super::centerline::{closest, heuristic_centerline, lane_polylines};
use super::config::WimpConfig;
use super::layers::MAX_KERNEL;
use crate::tensor::floats;

/// A rigid map from WIMP's frame to the sample frame: `sample = origin + R w`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rigid {
    /// The WIMP frame's origin in the sample frame.
    pub origin: [f32; 2],
    /// cos and sin of the rotation.
    pub cos_sin: (f32, f32),
}

impl Rigid {
    const IDENTITY: Rigid = Rigid {
        origin: [0.0, 0.0],
        cos_sin: (1.0, 0.0),
    };

    /// WIMP frame → sample frame.
    pub fn to_sample(&self, w: [f32; 2]) -> [f32; 2] {
        let (c, s) = self.cos_sin;
        [
            self.origin[0] + c * w[0] - s * w[1],
            self.origin[1] + s * w[0] + c * w[1],
        ]
    }

    /// Sample frame → WIMP frame.
    pub fn to_wimp(&self, p: [f32; 2]) -> [f32; 2] {
        let (c, s) = self.cos_sin;
        let d = [p[0] - self.origin[0], p[1] - self.origin[1]];
        [c * d[0] + s * d[1], -s * d[0] + c * d[1]]
    }
}

/// One scene as WIMP sees it, in its frame.
#[derive(Clone, Debug, PartialEq)]
pub struct WimpScene {
    /// Agents, the focal one first.
    pub agents: usize,
    /// Observed steps `T`.
    pub obs: usize,
    /// `[A · T]` positions, metres; zero where unobserved.
    pub positions: Vec<[f32; 2]>,
    /// `[A · T]` which positions are observed.
    pub observed: Vec<bool>,
    /// One centerline per agent, at least 2 points each.
    pub centerlines: Vec<Vec<[f32; 2]>>,
    /// Points of each centerline the encoder attends to (a prefix, at least 1).
    pub encoder_points: Vec<usize>,
    /// `[P]` the focal agent's future (empty without one).
    pub future: Vec<[f32; 2]>,
    /// WIMP frame → sample frame.
    pub frame: Rigid,
    /// Whether training may rotate it (the Cartesian frame).
    pub rotate: bool,
}

impl WimpScene {
    /// The scene of `sample` (its observed steps must be checked).
    pub fn build(sample: &Sample, config: &WimpConfig) -> Self {
        let obs = sample.focal_history.len();
        let lanes = lane_polylines(sample);
        let cl = config.centerline();
        let mut positions = sample.focal_history.clone();
        let mut observed = vec![true; obs];
        let mut centerlines = vec![heuristic_centerline(
            sample,
            &lanes,
            &sample.focal_history,
            &cl,
        )];
        for (history, mask) in sample
            .neighbour_history
            .iter()
            .zip(&sample.neighbour_history_mask)
        {
            if centerlines.len() > config.max_social {
                break;
            }
            let seen: Vec<[f32; 2]> = history
                .iter()
                .zip(mask)
                .filter(|&(_, &m)| m)
                .map(|(&p, _)| p)
                .collect();
            if seen.is_empty() || history.len() != obs || mask.len() != obs {
                continue;
            }
            centerlines.push(heuristic_centerline(sample, &lanes, &seen, &cl));
            positions.extend(
                history
                    .iter()
                    .zip(mask)
                    .map(|(&p, &m)| if m { p } else { [0.0, 0.0] }),
            );
            observed.extend_from_slice(mask);
        }
        let rotate = sample.frame == prep::Frame::Cartesian;
        let frame = if rotate {
            let (first, last) = (sample.focal_history[0], sample.focal_history[obs - 1]);
            let d = [last[0] - first[0], last[1] - first[1]];
            let n = d[0].hypot(d[1]);
            // Hardly moving: the sample's x axis (the agent's heading) stays.
            let cos_sin = if n >= 0.5 {
                (d[0] / n, d[1] / n)
            } else {
                (1.0, 0.0)
            };
            Rigid {
                origin: first,
                cos_sin,
            }
        } else {
            Rigid::IDENTITY
        };
        let ahead = (config.encoder_centerline_ahead_m / config.centerline_spacing_m).ceil();
        let encoder_points = centerlines
            .iter()
            .enumerate()
            .map(|(a, line)| {
                let last = (0..obs)
                    .rev()
                    .find(|&t| observed[a * obs + t])
                    .map_or([0.0, 0.0], |t| positions[a * obs + t]);
                let near = closest(line, last);
                (near + 1 + ahead.min(1e6) as usize).min(line.len())
            })
            .collect();
        let to = |p: [f32; 2]| frame.to_wimp(p);
        Self {
            agents: centerlines.len(),
            encoder_points,
            obs,
            positions: positions
                .iter()
                .zip(&observed)
                .map(|(&p, &m)| if m { to(p) } else { [0.0, 0.0] })
                .collect(),
            observed,
            centerlines: centerlines
                .into_iter()
                .map(|l| l.into_iter().map(to).collect())
                .collect(),
            future: sample
                .focal_future
                .as_ref()
                .map(|f| f.iter().map(|&p| to(p)).collect())
                .unwrap_or_default(),
            frame,
            rotate,
        }
    }

    /// The reference's training noise: every point `p ← R(θ) (p + t)`, `t`
    /// with both coordinates in `[0, shift)` and one sign, `θ` in `±[0,
    /// rotation)` (no rotation when the scene may not rotate).
    pub fn augmented(&self, rng: &mut SplitMix64, rotation_deg: f32, shift_m: f32) -> Self {
        let sign = |rng: &mut SplitMix64| if rng.unit() < 0.5 { -1.0f32 } else { 1.0 };
        let rot_sign = sign(rng);
        let theta = (rng.unit() as f32 * rotation_deg * rot_sign).to_radians();
        let shift_sign = sign(rng);
        let t = [
            rng.unit() as f32 * shift_m * shift_sign,
            rng.unit() as f32 * shift_m * shift_sign,
        ];
        let (c, s) = if self.rotate {
            (theta.cos(), theta.sin())
        } else {
            (1.0, 0.0)
        };
        let f = |p: [f32; 2]| {
            let q = [p[0] + t[0], p[1] + t[1]];
            [c * q[0] - s * q[1], s * q[0] + c * q[1]]
        };
        Self {
            positions: self
                .positions
                .iter()
                .zip(&self.observed)
                .map(|(&p, &m)| if m { f(p) } else { [0.0, 0.0] })
                .collect(),
            centerlines: self
                .centerlines
                .iter()
                .map(|l| l.iter().map(|&p| f(p)).collect())
                .collect(),
            future: self.future.iter().map(|&p| f(p)).collect(),
            ..self.clone()
        }
    }
}

/// A batch of scenes on the host: agents packed into rows (row `r` is agent
/// `agent_of[r]` of scene `scene_of[r]`).
pub(super) struct WimpBatch<'a> {
    pub(super) scenes: Vec<&'a WimpScene>,
    /// Agent slots per scene in the dense graph.
    pub(super) slots: usize,
    pub(super) scene_of: Vec<usize>,
    pub(super) agent_of: Vec<usize>,
    /// `[B]` the focal agents' rows.
    pub(super) focal_rows: Vec<u32>,
}

impl<'a> WimpBatch<'a> {
    pub(super) fn new(scenes: Vec<&'a WimpScene>) -> Self {
        let (mut scene_of, mut agent_of, mut focal_rows) = (Vec::new(), Vec::new(), Vec::new());
        for (b, s) in scenes.iter().enumerate() {
            focal_rows.push(scene_of.len() as u32);
            for a in 0..s.agents {
                scene_of.push(b);
                agent_of.push(a);
            }
        }
        Self {
            slots: scenes.iter().map(|s| s.agents).max().unwrap_or(1),
            scenes,
            scene_of,
            agent_of,
            focal_rows,
        }
    }

    pub(super) fn rows(&self) -> usize {
        self.scene_of.len()
    }

    pub(super) fn line(&self, row: usize) -> &[[f32; 2]] {
        &self.scenes[self.scene_of[row]].centerlines[self.agent_of[row]]
    }

    /// Row `row`'s velocity at step `t`: the per-coordinate median of its
    /// displacements over the `span` steps into `t` (those with both ends
    /// observed; zero without any). A median, not a mean: one step can jump
    /// (tracking noise, or a lane frame whose path passes the same place
    /// twice, as in a roundabout: docs/models/wimp.md).
    pub(super) fn velocity(&self, row: usize, t: usize, span: usize) -> [f32; 2] {
        let s = self.scenes[self.scene_of[row]];
        let base = self.agent_of[row] * s.obs;
        let (mut xs, mut ys) = (Vec::with_capacity(span), Vec::with_capacity(span));
        for k in t.saturating_sub(span) + 1..=t {
            let (i, j) = (base + k - 1, base + k);
            if k >= 1 && s.observed[i] && s.observed[j] {
                xs.push(s.positions[j][0] - s.positions[i][0]);
                ys.push(s.positions[j][1] - s.positions[i][1]);
            }
        }
        [median(&mut xs), median(&mut ys)]
    }

    /// The part of row `row`'s centerline the encoder attends to.
    pub(super) fn encoder_line(&self, row: usize) -> &[[f32; 2]] {
        let s = self.scenes[self.scene_of[row]];
        let a = self.agent_of[row];
        &s.centerlines[a][..s.encoder_points[a]]
    }

    /// The centerlines `lines` packed into one sequence `[1, 2, S]`, each
    /// after a gap of 2 zero points (and 2 after the last), so that the
    /// 5-wide convolutions see every line zero-padded exactly as alone; with
    /// each line's first index in the sequence.
    pub(super) fn packed_points<'b>(
        lines: impl Iterator<Item = &'b [[f32; 2]]>,
        scale: f32,
        device: &Device,
    ) -> (Tensor<3>, Vec<usize>) {
        let gap = MAX_KERNEL / 2;
        let (mut xs, mut ys, mut offsets) = (vec![0.0; gap], vec![0.0; gap], Vec::new());
        for line in lines {
            offsets.push(xs.len());
            xs.extend(line.iter().map(|p| p[0] * scale));
            ys.extend(line.iter().map(|p| p[1] * scale));
            xs.extend(std::iter::repeat_n(0.0, gap));
            ys.extend(std::iter::repeat_n(0.0, gap));
        }
        let len = xs.len();
        xs.extend(ys);
        (floats(xs, [1, 2, len], device), offsets)
    }

    pub(super) fn position(&self, row: usize, t: usize) -> [f32; 2] {
        let s = self.scenes[self.scene_of[row]];
        s.positions[self.agent_of[row] * s.obs + t]
    }

    /// The encoder's inputs over `t_obs` steps, row-major: `[N, 2, T]`
    /// positions (metres, zero where unobserved) and the `[N, T]` observed mask.
    pub(super) fn encoder_inputs(&self, t_obs: usize) -> (Vec<f32>, Vec<f32>) {
        let n = self.rows();
        let mut xy = vec![0.0f32; n * 2 * t_obs];
        let mut mask = vec![0.0f32; n * t_obs];
        for r in 0..n {
            let s = self.scenes[self.scene_of[r]];
            let a = self.agent_of[r];
            for t in 0..t_obs {
                let p = s.positions[a * t_obs + t];
                xy[(r * 2) * t_obs + t] = p[0];
                xy[(r * 2 + 1) * t_obs + t] = p[1];
                mask[r * t_obs + t] = f32::from(u8::from(s.observed[a * t_obs + t]));
            }
        }
        (xy, mask)
    }

    /// The dense `[B, A]` scene graph of [`Self::slots`] per scene: each slot's
    /// row (padding slots point at row `N`, a zero row the caller appends),
    /// and the `[B, A, A]` adjacency (both slots real).
    pub(super) fn dense_slots(&self) -> (Vec<u32>, Vec<bool>) {
        let (n, b, a) = (self.rows(), self.scenes.len(), self.slots);
        let mut slot_row = vec![n as u32; b * a];
        for r in 0..n {
            slot_row[self.scene_of[r] * a + self.agent_of[r]] = r as u32;
        }
        let real_slot: Vec<bool> = slot_row.iter().map(|&r| (r as usize) < n).collect();
        let adjacency: Vec<bool> = (0..b * a * a)
            .map(|i| {
                let (s, rest) = (i / (a * a), i % (a * a));
                real_slot[s * a + rest / a] && real_slot[s * a + rest % a]
            })
            .collect();
        (slot_row, adjacency)
    }
}

/// The median of `v` (the mean of the middle two for an even count; 0 when empty).
fn median(v: &mut [f32]) -> f32 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f32::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}
