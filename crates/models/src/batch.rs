//! Batch builders shared by every model: padded dense arrays from
//! [`Sample`]s, with masks, and the edge lists of one disjoint batch graph.
//!
//! Layout: agent 0 of every sample is the focal agent, then its neighbours in
//! sample order (nearest first). Dense arrays are row-major and padded to the
//! largest sample of the batch; padded and unobserved entries are 0 with a
//! `false` mask. Graph nodes are numbered compactly: sample `b`'s agent `a` is
//! node `offsets[b] + a`, so padding never changes an edge, and a sample's
//! edges are the same in any batch up to its offset.

use prep::Sample;

/// Agents of a batch over a run of steps (history or future).
#[derive(Clone, Debug, PartialEq)]
pub struct AgentBatch {
    /// Samples `B`.
    pub batch: usize,
    /// Agents per sample after padding `A` (the largest count in the batch).
    pub agents: usize,
    /// Steps `T`.
    pub steps: usize,
    /// `[B, A, T, 2]` positions in each sample's frame, metres (0 where masked).
    pub positions: Vec<f32>,
    /// `[B, A, T]`: the position is observed.
    pub mask: Vec<bool>,
    /// `[B]` real agents of each sample.
    pub counts: Vec<usize>,
    /// `[B + 1]` first graph node of each sample; the last entry is the node count.
    pub offsets: Vec<usize>,
    /// Agents left out because a sample had more than the cap.
    pub truncated: usize,
}

impl AgentBatch {
    /// Index of `(b, a, t)` in [`Self::mask`] (times 2: in [`Self::positions`]).
    pub fn index(&self, b: usize, a: usize, t: usize) -> usize {
        (b * self.agents + a) * self.steps + t
    }

    /// Position of agent `a` of sample `b` at step `t`, if observed.
    pub fn position(&self, b: usize, a: usize, t: usize) -> Option<[f32; 2]> {
        let i = self.index(b, a, t);
        self.mask[i].then(|| [self.positions[2 * i], self.positions[2 * i + 1]])
    }

    /// Graph node of agent `a` of sample `b`.
    pub fn node(&self, b: usize, a: usize) -> usize {
        self.offsets[b] + a
    }

    /// Graph nodes in the batch.
    pub fn nodes(&self) -> usize {
        self.offsets.last().copied().unwrap_or(0)
    }

    /// For each graph node, its row `b * A + a` in the padded `[B * A, ...]` layout
    /// (for a `select` from dense to compact).
    pub fn padded_rows(&self) -> Vec<u32> {
        (0..self.batch)
            .flat_map(|b| (0..self.counts[b]).map(move |a| (b * self.agents + a) as u32))
            .collect()
    }
}

/// One agent's positions and mask over a run of steps.
type AgentSteps<'a> = (&'a [[f32; 2]], Option<&'a [bool]>);

fn agents_over<'a>(
    per_sample: &[Vec<AgentSteps<'a>>],
    steps: usize,
    max_agents: usize,
) -> AgentBatch {
    let batch = per_sample.len();
    let counts: Vec<usize> = per_sample.iter().map(|a| a.len().min(max_agents)).collect();
    let truncated = per_sample
        .iter()
        .map(|a| a.len().saturating_sub(max_agents))
        .sum();
    let agents = counts.iter().copied().max().unwrap_or(0);
    let mut offsets = Vec::with_capacity(batch + 1);
    offsets.push(0);
    for c in &counts {
        offsets.push(offsets[offsets.len() - 1] + c);
    }
    let mut out = AgentBatch {
        batch,
        agents,
        steps,
        positions: vec![0.0; batch * agents * steps * 2],
        mask: vec![false; batch * agents * steps],
        counts,
        offsets,
        truncated,
    };
    for (b, sample_agents) in per_sample.iter().enumerate() {
        for (a, (points, mask)) in sample_agents.iter().take(max_agents).enumerate() {
            for t in 0..steps.min(points.len()) {
                if mask.is_none_or(|m| m.get(t).copied().unwrap_or(false)) {
                    let i = out.index(b, a, t);
                    out.mask[i] = true;
                    out.positions[2 * i] = points[t][0];
                    out.positions[2 * i + 1] = points[t][1];
                }
            }
        }
    }
    out
}

/// Observed histories of the focal agent and its neighbours, `[B, A, obs, 2]`,
/// at most `max_agents` per sample (focal included).
pub fn histories(samples: &[&Sample], max_agents: usize) -> AgentBatch {
    let steps = samples.iter().map(|s| s.obs_steps).max().unwrap_or(0);
    let per_sample: Vec<Vec<AgentSteps<'_>>> = samples
        .iter()
        .map(|s| {
            std::iter::once((s.focal_history.as_slice(), None))
                .chain(
                    s.neighbour_history
                        .iter()
                        .zip(&s.neighbour_history_mask)
                        .map(|(h, m)| (h.as_slice(), Some(m.as_slice()))),
                )
                .collect()
        })
        .collect();
    agents_over(&per_sample, steps, max_agents)
}

/// Ground-truth futures of the same agents as [`histories`], `[B, A, pred, 2]`:
/// the focal future where the scenario has one, every neighbour's observed
/// future steps (HiVT and LaneGCN train on every agent with a future).
pub fn futures(samples: &[&Sample], max_agents: usize) -> AgentBatch {
    let steps = samples.iter().map(|s| s.pred_steps).max().unwrap_or(0);
    const NONE: &[[f32; 2]] = &[];
    let per_sample: Vec<Vec<AgentSteps<'_>>> = samples
        .iter()
        .map(|s| {
            std::iter::once((s.focal_future.as_deref().unwrap_or(NONE), None))
                .chain(
                    s.neighbour_future
                        .iter()
                        .zip(&s.neighbour_future_mask)
                        .map(|(f, m)| (f.as_slice(), Some(m.as_slice()))),
                )
                .collect()
        })
        .collect();
    agents_over(&per_sample, steps, max_agents)
}

/// Attributes per lane vector in [`LaneBatch::attributes`].
pub const LANE_ATTRIBUTES: usize = 3;

/// Lane centerline vectors of a batch.
#[derive(Clone, Debug, PartialEq)]
pub struct LaneBatch {
    /// Samples `B`.
    pub batch: usize,
    /// Vectors per sample after padding `V`.
    pub vectors: usize,
    /// `[B, V, 4]` as `(x0, y0, x1, y1)` in each sample's frame, metres.
    pub xy: Vec<f32>,
    /// `[B, V, 3]`: is-intersection (0/1), turn (−1 left, 0, 1 right), traffic control (0/1).
    pub attributes: Vec<f32>,
    /// `[B, V]`: a real vector.
    pub mask: Vec<bool>,
    /// `[B]` real vectors per sample.
    pub counts: Vec<usize>,
    /// `[B + 1]` first graph node of each sample's vectors.
    pub offsets: Vec<usize>,
    /// Vectors left out because a sample had more than the cap.
    pub truncated: usize,
}

impl LaneBatch {
    /// Vector `v` of sample `b`, `(x0, y0, x1, y1)`, if real.
    pub fn vector(&self, b: usize, v: usize) -> Option<[f32; 4]> {
        let i = b * self.vectors + v;
        self.mask[i].then(|| {
            let x = &self.xy[4 * i..4 * i + 4];
            [x[0], x[1], x[2], x[3]]
        })
    }

    /// Graph node of vector `v` of sample `b`.
    pub fn node(&self, b: usize, v: usize) -> usize {
        self.offsets[b] + v
    }
}

/// The lane vectors of every sample, at most `max_vectors` each (in sample
/// order: the nearest lanes first).
pub fn lanes(samples: &[&Sample], max_vectors: usize) -> LaneBatch {
    let batch = samples.len();
    let counts: Vec<usize> = samples
        .iter()
        .map(|s| s.lane_vectors.len().min(max_vectors))
        .collect();
    let truncated = samples
        .iter()
        .map(|s| s.lane_vectors.len().saturating_sub(max_vectors))
        .sum();
    let vectors = counts.iter().copied().max().unwrap_or(0);
    let mut offsets = vec![0];
    for c in &counts {
        offsets.push(offsets[offsets.len() - 1] + c);
    }
    let mut out = LaneBatch {
        batch,
        vectors,
        xy: vec![0.0; batch * vectors * 4],
        attributes: vec![0.0; batch * vectors * LANE_ATTRIBUTES],
        mask: vec![false; batch * vectors],
        counts,
        offsets,
        truncated,
    };
    for (b, s) in samples.iter().enumerate() {
        for v in 0..out.counts[b] {
            let i = b * vectors + v;
            out.mask[i] = true;
            out.xy[4 * i..4 * i + 4].copy_from_slice(&s.lane_vectors[v]);
            if let Some(a) = s
                .lane_of_vector
                .get(v)
                .and_then(|&l| s.lane_attributes.get(l as usize))
            {
                out.attributes[3 * i] = f32::from(u8::from(a.is_intersection));
                out.attributes[3 * i + 1] = f32::from(a.turn);
                out.attributes[3 * i + 2] = f32::from(u8::from(a.has_traffic_control));
            }
        }
    }
    out
}

/// Directed edges `src → dst` between graph nodes of one disjoint batch graph.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Edges {
    /// Source nodes.
    pub src: Vec<u32>,
    /// Destination nodes.
    pub dst: Vec<u32>,
}

impl Edges {
    /// Number of edges.
    pub fn len(&self) -> usize {
        self.src.len()
    }

    /// Whether there is no edge.
    pub fn is_empty(&self) -> bool {
        self.src.is_empty()
    }
}

fn squared_distance(p: [f32; 2], q: [f32; 2]) -> f32 {
    (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)
}

/// Ordered pairs `(i → j)`, `i ≠ j`, of agents of the same sample that are both
/// observed at `step` and at most `radius_m` apart there; sorted by (dst, src).
pub fn agent_agent_edges(agents: &AgentBatch, step: usize, radius_m: f32) -> Edges {
    let r2 = radius_m * radius_m;
    let mut edges = Edges::default();
    for b in 0..agents.batch {
        let n = agents.counts[b];
        for j in 0..n {
            let Some(pj) = agents.position(b, j, step) else {
                continue;
            };
            for i in 0..n {
                if i == j {
                    continue;
                }
                if let Some(pi) = agents.position(b, i, step)
                    && squared_distance(pi, pj) <= r2
                {
                    edges.src.push(agents.node(b, i) as u32);
                    edges.dst.push(agents.node(b, j) as u32);
                }
            }
        }
    }
    edges
}

/// Squared distance from `p` to the segment `(x0, y0)–(x1, y1)`.
fn squared_distance_to_segment(p: [f32; 2], v: [f32; 4]) -> f32 {
    let (ax, ay, dx, dy) = (v[0], v[1], v[2] - v[0], v[3] - v[1]);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 {
        (((p[0] - ax) * dx + (p[1] - ay) * dy) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    squared_distance(p, [ax + t * dx, ay + t * dy])
}

/// Edges `lane vector → agent` of the same sample where the agent is observed at
/// `step` and the vector's segment passes within `radius_m` of it; sources are
/// lane nodes ([`LaneBatch::node`]), destinations agent nodes; sorted by (dst, src).
pub fn lane_agent_edges(
    lanes: &LaneBatch,
    agents: &AgentBatch,
    step: usize,
    radius_m: f32,
) -> Edges {
    let r2 = radius_m * radius_m;
    let mut edges = Edges::default();
    for b in 0..agents.batch.min(lanes.batch) {
        for a in 0..agents.counts[b] {
            let Some(p) = agents.position(b, a, step) else {
                continue;
            };
            for v in 0..lanes.counts[b] {
                if let Some(seg) = lanes.vector(b, v)
                    && squared_distance_to_segment(p, seg) <= r2
                {
                    edges.src.push(lanes.node(b, v) as u32);
                    edges.dst.push(agents.node(b, a) as u32);
                }
            }
        }
    }
    edges
}
