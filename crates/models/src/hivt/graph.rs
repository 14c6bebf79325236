//! HiVT's scene graph, built on the host for one disjoint batch graph.
//!
//! Every rotation HiVT applies is a function of the data only, so all of them are
//! done here, once per batch, and the network sees ready edge features:
//!
//! * each agent `i` has a heading `θᵢ` from its last two observed steps (0 when it
//!   was observed once); its inputs and targets are rotated into its own frame by
//!   `R(−θᵢ)`;
//! * agent–agent edge `j → i` at step `t` (both observed, within the local radius)
//!   carries `x_j(t)` (agent `j`'s displacement) and `p_j(t) − p_i(t)`, both rotated
//!   by `R(−θᵢ)`;
//! * lane → actor edge `l → i` (actor observed at the last step, the lane vector's
//!   start within the lane radius of it) carries the vector `e_l − s_l` and
//!   `s_l − p_i(T)`, rotated by `R(−θᵢ)`, and the lane's three categoricals;
//! * global edge `j → i` (both observed at the last step, any distance) carries
//!   `p_j(T) − p_i(T)` rotated by `R(−θᵢ)` and `(cos, sin)(θ_j − θᵢ)`.
//!
//! Node-step `(n, t)` of the local encoder is row `n · T + t`, so the encoder's
//! `[N · T, D]` output reshapes to `[N, T, D]` for the temporal transformer.

use prep::Sample;

use super::config::HivtConfig;

/// Agents of a sample that HiVT uses: the focal agent (index 0), then each
/// neighbour observed at some historical step, in sample order, at most `cap`.
/// One agent's positions over the observed steps and over the future steps.
type AgentSteps = (Vec<Option<[f64; 2]>>, Vec<Option<[f64; 2]>>);

fn agents_of(sample: &Sample, cap: usize) -> Vec<AgentSteps> {
    let obs = sample.obs_steps;
    let pred = sample.pred_steps;
    let mut out = Vec::new();
    let focal_future: Vec<Option<[f64; 2]>> = match &sample.focal_future {
        Some(f) => f.iter().map(|p| Some(wide(*p))).collect(),
        None => vec![None; pred],
    };
    out.push((
        sample
            .focal_history
            .iter()
            .map(|p| Some(wide(*p)))
            .collect(),
        focal_future,
    ));
    for (n, history) in sample.neighbour_history.iter().enumerate() {
        if out.len() >= cap {
            break;
        }
        let mask = &sample.neighbour_history_mask[n];
        let h: Vec<Option<[f64; 2]>> = (0..obs)
            .map(|t| {
                (mask.get(t).copied().unwrap_or(false) && t < history.len())
                    .then(|| wide(history[t]))
            })
            .collect();
        if h.iter().all(Option::is_none) {
            continue;
        }
        let future = sample.neighbour_future.get(n);
        let fmask = sample.neighbour_future_mask.get(n);
        let f: Vec<Option<[f64; 2]>> = (0..pred)
            .map(|t| match (future, fmask) {
                (Some(f), Some(m)) if t < f.len() && m.get(t).copied().unwrap_or(false) => {
                    Some(wide(f[t]))
                }
                _ => None,
            })
            .collect();
        out.push((h, f));
    }
    out
}

// The geometry is done in f64 and stored in f32: the rotations then add no
// rounding of their own, so rotating a scene rotates the predictions to 1e-4 m.

fn wide(p: [f32; 2]) -> [f64; 2] {
    [f64::from(p[0]), f64::from(p[1])]
}

fn narrow(p: [f64; 2]) -> [f32; 2] {
    [p[0] as f32, p[1] as f32]
}

/// `v` rotated by `−θ` (into a frame whose x axis has heading `θ`), given
/// `(cos θ, sin θ)`, stored in f32.
fn rotate_into(v: [f64; 2], (c, s): (f64, f64)) -> [f32; 2] {
    narrow([c * v[0] + s * v[1], -s * v[0] + c * v[1]])
}

/// `v` rotated by `+θ` (back out of that frame).
pub(crate) fn rotate_out(v: [f64; 2], (c, s): (f64, f64)) -> [f64; 2] {
    [c * v[0] - s * v[1], s * v[0] + c * v[1]]
}

fn sub(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] - b[0], a[1] - b[1]]
}

fn norm2(v: [f64; 2]) -> f64 {
    v[0] * v[0] + v[1] * v[1]
}

/// Displacements that the velocity prior's median takes, at most.
pub const VELOCITY_STEPS: usize = 5;

/// Per-coordinate median of `values` (0 for none).
fn median(mut values: Vec<f64>) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    values.sort_by(f64::total_cmp);
    let m = values.len() / 2;
    if values.len() % 2 == 1 {
        values[m]
    } else {
        0.5 * (values[m - 1] + values[m])
    }
}

/// `history`'s velocity in the frame `cs`, metres per step (see
/// [`SceneBatch::velocity`]).
fn velocity(history: &[Option<[f64; 2]>], cs: (f64, f64)) -> [f32; 2] {
    let steps: Vec<[f64; 2]> = history
        .windows(2)
        .rev()
        .filter_map(|w| Some(sub(w[1]?, w[0]?)))
        .take(VELOCITY_STEPS)
        .collect();
    let v = [
        median(steps.iter().map(|d| d[0]).collect()),
        median(steps.iter().map(|d| d[1]).collect()),
    ];
    rotate_into(v, cs)
}

/// One batch of scenes as flat host arrays (row-major), ready for tensors.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SceneBatch {
    /// Graph nodes (agents over all samples) `N`.
    pub nodes: usize,
    /// Observed steps `T`.
    pub obs: usize,
    /// Future steps `P`.
    pub pred: usize,
    /// `[N · T, 2]` each agent's displacement at each step in its own frame, metres
    /// (0 at the first step and where either end is unobserved).
    pub displacement: Vec<f32>,
    /// `[N · T]` the agent is not observed at the step (HiVT's padding mask).
    pub padding: Vec<bool>,
    /// `[N · T]` the agent is observed at the step but not at the one before.
    pub bos: Vec<bool>,
    /// Agent–agent edges: destination node-step `n · T + t`.
    pub aa_dst: Vec<u32>,
    /// `[E, 2]` the source agent's displacement, in the destination's frame.
    pub aa_source: Vec<f32>,
    /// `[E, 2]` source minus destination position, in the destination's frame, metres.
    pub aa_relative: Vec<f32>,
    /// Lane → actor edges: destination agent node.
    pub al_dst: Vec<u32>,
    /// `[L, 2]` lane vector (end − start), in the actor's frame, metres.
    pub al_vector: Vec<f32>,
    /// `[L, 2]` lane start minus actor position, in the actor's frame, metres.
    pub al_relative: Vec<f32>,
    /// `[L]` is-intersection index (0, 1).
    pub al_intersection: Vec<u32>,
    /// `[L]` turn index (0 none, 1 left, 2 right).
    pub al_turn: Vec<u32>,
    /// `[L]` traffic-control index (0, 1).
    pub al_control: Vec<u32>,
    /// Global edges: source agent node.
    pub gl_src: Vec<u32>,
    /// Global edges: destination agent node.
    pub gl_dst: Vec<u32>,
    /// `[G, 2]` source minus destination position at the last step, destination frame.
    pub gl_relative: Vec<f32>,
    /// `[G, 2]` `(cos, sin)` of the source's heading minus the destination's.
    pub gl_heading: Vec<f32>,
    /// `[N, P, 2]` future positions minus the last observed one, agent frame, metres.
    pub target: Vec<f32>,
    /// `[N, P]` the target step is observed (and the agent is predicted).
    pub target_mask: Vec<bool>,
    /// `[N, 2]` each agent's velocity in its own frame, metres per step: the
    /// per-coordinate median of its last (up to [`VELOCITY_STEPS`]) displacements
    /// between consecutive observed steps; 0 with fewer than two observations
    /// (the constant-velocity prior of [`HivtConfig::predict_offsets`]).
    pub velocity: Vec<f32>,
    /// `[N]` `(cos θ, sin θ)` of each agent's heading in the sample frame.
    pub heading: Vec<(f64, f64)>,
    /// `[N]` each agent's last observed position in the sample frame (0 if unobserved there).
    pub last: Vec<[f64; 2]>,
    /// `[B]` the focal agent's node of each sample.
    pub focal: Vec<u32>,
    /// Agents left out by the cap.
    pub truncated_agents: usize,
}

impl SceneBatch {
    /// Builds the graph of `samples` (all of `obs` + `pred` steps).
    pub fn build(samples: &[&Sample], config: &HivtConfig, obs: usize, pred: usize) -> Self {
        let r2 = f64::from(config.local_radius_m).powi(2);
        let lane_r2 = f64::from(config.lane_radius_m).powi(2);
        let mut b = SceneBatch {
            obs,
            pred,
            ..Self::default()
        };
        for sample in samples {
            let base = b.nodes;
            let all = 1 + sample
                .neighbour_history_mask
                .iter()
                .filter(|m| m.iter().any(|&x| x))
                .count();
            let agents = agents_of(sample, config.max_agents);
            b.truncated_agents += all.saturating_sub(agents.len());
            b.focal.push(base as u32);
            let n = agents.len();
            // Headings, last positions, displacements.
            let mut cs = Vec::with_capacity(n);
            let mut observed_last = Vec::with_capacity(n);
            for (history, _) in &agents {
                let seen: Vec<usize> = (0..obs).filter(|&t| history[t].is_some()).collect();
                let theta = match seen.as_slice() {
                    [.., a, z] => {
                        let (pa, pz) = (
                            history[*a].unwrap_or_default(),
                            history[*z].unwrap_or_default(),
                        );
                        let d = sub(pz, pa);
                        if norm2(d) > 0.0 {
                            d[1].atan2(d[0])
                        } else {
                            0.0
                        }
                    }
                    _ => 0.0,
                };
                cs.push((theta.cos(), theta.sin()));
                observed_last.push(history[obs - 1].is_some() && seen.len() > 1);
                b.last.push(history[obs - 1].unwrap_or_default());
            }
            for (a, (history, future)) in agents.iter().enumerate() {
                b.velocity.extend(velocity(history, cs[a]));
                for t in 0..obs {
                    let d = match (t.checked_sub(1).and_then(|p| history[p]), history[t]) {
                        (Some(p), Some(q)) => rotate_into(sub(q, p), cs[a]),
                        _ => [0.0f32, 0.0],
                    };
                    b.displacement.extend(d);
                    b.padding.push(history[t].is_none());
                    b.bos
                        .push(history[t].is_some() && (t == 0 || history[t - 1].is_none()));
                }
                // Targets: only agents observed at the last step with a heading
                // (only the focal agent with `train_focal_only`).
                let origin = history[obs - 1];
                for t in 0..pred {
                    let trained = observed_last[a] && (a == 0 || !config.train_focal_only);
                    match (trained, origin, future.get(t).copied().flatten()) {
                        (true, Some(o), Some(p)) => {
                            b.target.extend(rotate_into(sub(p, o), cs[a]));
                            b.target_mask.push(true);
                        }
                        _ => {
                            b.target.extend([0.0, 0.0]);
                            b.target_mask.push(false);
                        }
                    }
                }
            }
            // Agent–agent edges per step, within the local radius.
            for t in 0..obs {
                for i in 0..n {
                    let Some(pi) = agents[i].0[t] else { continue };
                    for (j, (history_j, _)) in agents.iter().enumerate() {
                        if i == j {
                            continue;
                        }
                        let Some(pj) = history_j[t] else { continue };
                        let rel = sub(pj, pi);
                        if norm2(rel) > r2 {
                            continue;
                        }
                        let xj = t
                            .checked_sub(1)
                            .and_then(|p| history_j[p])
                            .map_or([0.0, 0.0], |prev| sub(pj, prev));
                        b.aa_dst.push(((base + i) * obs + t) as u32);
                        b.aa_source.extend(rotate_into(xj, cs[i]));
                        b.aa_relative.extend(rotate_into(rel, cs[i]));
                    }
                }
            }
            // Lane → actor edges at the last step.
            for i in 0..n {
                let Some(pi) = agents[i].0[obs - 1] else {
                    continue;
                };
                for (v, seg) in sample
                    .lane_vectors
                    .iter()
                    .take(config.max_lane_vectors)
                    .enumerate()
                {
                    let start = wide([seg[0], seg[1]]);
                    let rel = sub(start, pi);
                    if norm2(rel) >= lane_r2 {
                        continue;
                    }
                    let attrs = sample
                        .lane_of_vector
                        .get(v)
                        .and_then(|&l| sample.lane_attributes.get(l as usize));
                    b.al_dst.push((base + i) as u32);
                    b.al_vector
                        .extend(rotate_into(sub(wide([seg[2], seg[3]]), start), cs[i]));
                    b.al_relative.extend(rotate_into(rel, cs[i]));
                    b.al_intersection
                        .push(u32::from(attrs.is_some_and(|a| a.is_intersection)));
                    b.al_turn.push(match attrs.map_or(0, |a| a.turn) {
                        t if t < 0 => 1,
                        0 => 0,
                        _ => 2,
                    });
                    b.al_control
                        .push(u32::from(attrs.is_some_and(|a| a.has_traffic_control)));
                }
            }
            // Global edges: all pairs observed at the last step.
            for i in 0..n {
                let Some(pi) = agents[i].0[obs - 1] else {
                    continue;
                };
                for j in 0..n {
                    if i == j {
                        continue;
                    }
                    let Some(pj) = agents[j].0[obs - 1] else {
                        continue;
                    };
                    b.gl_src.push((base + j) as u32);
                    b.gl_dst.push((base + i) as u32);
                    b.gl_relative.extend(rotate_into(sub(pj, pi), cs[i]));
                    // cos/sin of θ_j − θ_i.
                    let ((ci, si), (cj, sj)) = (cs[i], cs[j]);
                    b.gl_heading
                        .extend(narrow([cj * ci + sj * si, sj * ci - cj * si]));
                }
            }
            b.heading.extend(cs);
            b.nodes += n;
        }
        b
    }

    /// A two-agent scene with one edge of every kind, for drawing every weight
    /// ([`crate::Network::touch`]).
    pub fn touch(obs: usize, pred: usize) -> Self {
        let nodes = 2;
        let mut b = SceneBatch {
            nodes,
            obs,
            pred,
            displacement: vec![0.1; nodes * obs * 2],
            padding: vec![false; nodes * obs],
            bos: (0..nodes * obs).map(|i| i % obs == 0).collect(),
            target: vec![0.0; nodes * pred * 2],
            target_mask: vec![true; nodes * pred],
            velocity: vec![0.5; nodes * 2],
            heading: vec![(1.0, 0.0); nodes],
            last: vec![[0.0, 0.0]; nodes],
            focal: vec![0],
            ..Self::default()
        };
        for (src, dst) in [(0u32, 1u32), (1, 0)] {
            b.aa_dst.push(dst * obs as u32);
            b.aa_source.extend([0.1, 0.0]);
            b.aa_relative.extend([1.0, 0.0]);
            b.al_dst.push(dst);
            b.al_vector.extend([1.0, 0.0]);
            b.al_relative.extend([0.0, 1.0]);
            b.al_intersection.push(1);
            b.al_turn.push(2);
            b.al_control.push(1);
            b.gl_src.push(src);
            b.gl_dst.push(dst);
            b.gl_relative.extend([1.0, 0.0]);
            b.gl_heading.extend([1.0, 0.0]);
        }
        b
    }

    /// Nodes with at least one target step, and their counts of target steps.
    pub fn predicted_nodes(&self) -> (Vec<u32>, Vec<f32>) {
        let mut nodes = Vec::new();
        let mut steps = Vec::new();
        for n in 0..self.nodes {
            let c = self.target_mask[n * self.pred..(n + 1) * self.pred]
                .iter()
                .filter(|&&m| m)
                .count();
            if c > 0 {
                nodes.push(n as u32);
                steps.push(c as f32);
            }
        }
        (nodes, steps)
    }
}
