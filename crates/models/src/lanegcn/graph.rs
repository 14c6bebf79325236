//! LaneGCN's inputs on the host, built once per sample and cached
//! ([`SceneGraph::build`]), then concatenated into one disjoint batch graph
//! ([`GraphBatch::build`]).
//!
//! * **Actors**: the focal agent (actor 0) and every neighbour observed at the
//!   last observed step, each as `[3, T]` = (Δx, Δy, valid) over its last
//!   contiguous observed run (LaneGCN's `get_obj_feats`: the first step of the
//!   run has Δ = 0), and its position at the last step (`ctrs`).
//! * **Lane graph**: one node per lane centerline segment (its midpoint and its
//!   vector); predecessor / successor edges within a lane and across lanes of the
//!   sample, dilated to `2^i` steps by boolean matrix squaring (LaneGCN's
//!   `preprocess`); one left / right edge per node to the nearest node of its
//!   left / right neighbour lane within [`GraphConfig::cross_lane_m`] whose
//!   direction differs by less than 45°.
//! * **Attention pairs**: map node ← actor within `actor_to_map_m`, actor ← map
//!   node within `map_to_actor_m`, actor ← actor within `actor_to_actor_m`
//!   (self-pairs included, as the reference's distance mask does).
//!
//! Edges are [`Edges`] with `dst` the node that receives (LaneGCN's `u` / `hi`)
//! and `src` the one it reads (`v` / `wi`), numbered within the sample.

use prep::Sample;

use crate::batch::Edges;

/// The parts of the config the graph depends on.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GraphConfig {
    /// Actors per scene (focal included), nearest first.
    pub max_actors: usize,
    /// Lane nodes per scene (nearest lanes first).
    pub max_lane_nodes: usize,
    /// Dilation scales: edges to `2^0 … 2^(scales−1)` steps ahead and behind.
    pub scales: usize,
    /// Left / right edges reach at most this far, metres.
    pub cross_lane_m: f32,
    /// Actor → map attention radius, metres.
    pub actor_to_map_m: f32,
    /// Map → actor attention radius, metres.
    pub map_to_actor_m: f32,
    /// Actor → actor attention radius, metres.
    pub actor_to_actor_m: f32,
}

/// One sample's actors, lane graph and attention pairs.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneGraph {
    /// Actors `A` (the focal agent is actor 0).
    pub actors: usize,
    /// Observed steps `T`.
    pub obs: usize,
    /// Future steps `P`.
    pub pred: usize,
    /// `[A, 3, T]`: Δx, Δy (metres) and valid, channel-major per actor.
    pub actor_features: Vec<f32>,
    /// `[A]` positions at the last observed step, metres.
    pub actor_ctrs: Vec<[f32; 2]>,
    /// `[A, P]` ground-truth future positions (0 where unknown), metres.
    pub future: Vec<[f32; 2]>,
    /// `[A, P]`: the future position is known.
    pub has_future: Vec<bool>,
    /// `[M]` lane node midpoints, metres.
    pub node_ctrs: Vec<[f32; 2]>,
    /// `[M]` lane node vectors (end − start), metres.
    pub node_feats: Vec<[f32; 2]>,
    /// `[M, 4]`: turn left, turn right, traffic control, intersection (0/1).
    pub node_meta: Vec<[f32; 4]>,
    /// Predecessor edges per scale: `dst` reaches `src` in `2^i` steps backwards.
    pub pre: Vec<Edges>,
    /// Successor edges per scale.
    pub suc: Vec<Edges>,
    /// Node → nearest node of its left neighbour lane.
    pub left: Edges,
    /// Node → nearest node of its right neighbour lane.
    pub right: Edges,
    /// Map node (dst) ← actor (src) pairs.
    pub actor_to_map: Edges,
    /// Actor (dst) ← map node (src) pairs.
    pub map_to_actor: Edges,
    /// Actor (dst) ← actor (src) pairs.
    pub actor_to_actor: Edges,
    /// Actors left out by the cap.
    pub truncated_actors: usize,
    /// Lane nodes left out by the cap.
    pub truncated_nodes: usize,
}

impl SceneGraph {
    /// Lane nodes `M`.
    pub fn nodes(&self) -> usize {
        self.node_ctrs.len()
    }

    /// Builds the graph of one sample; `obs` and `pred` are the model's steps.
    pub fn build(sample: &Sample, config: &GraphConfig, obs: usize, pred: usize) -> Self {
        let mut g = SceneGraph {
            actors: 0,
            obs,
            pred,
            actor_features: Vec::new(),
            actor_ctrs: Vec::new(),
            future: Vec::new(),
            has_future: Vec::new(),
            node_ctrs: Vec::new(),
            node_feats: Vec::new(),
            node_meta: Vec::new(),
            pre: Vec::new(),
            suc: Vec::new(),
            left: Edges::default(),
            right: Edges::default(),
            actor_to_map: Edges::default(),
            map_to_actor: Edges::default(),
            actor_to_actor: Edges::default(),
            truncated_actors: 0,
            truncated_nodes: 0,
        };
        g.add_actors(sample, config.max_actors);
        let lane_nodes = g.add_nodes(sample, config.max_lane_nodes);
        let (pre, suc) = lane_adjacency(sample, &lane_nodes);
        g.pre = dilate(&pre, g.nodes(), config.scales);
        g.suc = dilate(&suc, g.nodes(), config.scales);
        (g.left, g.right) = cross_lane_edges(sample, &lane_nodes, &g, config.cross_lane_m);
        g.actor_to_map = pairs_within(&g.node_ctrs, &g.actor_ctrs, config.actor_to_map_m);
        g.map_to_actor = pairs_within(&g.actor_ctrs, &g.node_ctrs, config.map_to_actor_m);
        g.actor_to_actor = pairs_within(&g.actor_ctrs, &g.actor_ctrs, config.actor_to_actor_m);
        g
    }

    fn add_actors(&mut self, sample: &Sample, max_actors: usize) {
        let (obs, pred) = (self.obs, self.pred);
        let focal_mask = vec![true; sample.focal_history.len()];
        let focal_future = sample.focal_future.as_deref().unwrap_or(&[]);
        let focal_future_mask = vec![true; focal_future.len()];
        let agents = std::iter::once((
            sample.focal_history.as_slice(),
            focal_mask.as_slice(),
            focal_future,
            focal_future_mask.as_slice(),
        ))
        .chain(
            sample
                .neighbour_history
                .iter()
                .zip(&sample.neighbour_history_mask)
                .zip(
                    sample
                        .neighbour_future
                        .iter()
                        .zip(&sample.neighbour_future_mask),
                )
                .map(|((h, hm), (f, fm))| {
                    (h.as_slice(), hm.as_slice(), f.as_slice(), fm.as_slice())
                }),
        );
        let observed_last = |m: &[bool]| obs > 0 && m.get(obs - 1).copied().unwrap_or(false);
        let mut seen = 0usize;
        for (history, mask, future, future_mask) in agents {
            if !observed_last(mask) || history.len() < obs {
                continue;
            }
            seen += 1;
            if self.actors == max_actors {
                continue;
            }
            self.actors += 1;
            // The last contiguous observed run, ending at the last step.
            let first = (0..obs)
                .rev()
                .take_while(|&t| mask[t])
                .last()
                .unwrap_or(obs - 1);
            let mut f = vec![0.0f32; 3 * obs];
            for t in first..obs {
                if t > first {
                    f[t] = history[t][0] - history[t - 1][0];
                    f[obs + t] = history[t][1] - history[t - 1][1];
                }
                f[2 * obs + t] = 1.0;
            }
            self.actor_features.extend(f);
            self.actor_ctrs.push(history[obs - 1]);
            for t in 0..pred {
                let known = future_mask.get(t).copied().unwrap_or(false) && t < future.len();
                self.future.push(if known { future[t] } else { [0.0, 0.0] });
                self.has_future.push(known);
            }
        }
        self.truncated_actors = seen - self.actors;
    }

    /// Adds the lane nodes; returns each sample lane's node range.
    fn add_nodes(&mut self, sample: &Sample, max_nodes: usize) -> Vec<LaneNodes> {
        let mut lanes = vec![LaneNodes::default(); sample.lane_attributes.len()];
        let mut last_lane: Option<usize> = None;
        for (v, seg) in sample.lane_vectors.iter().enumerate() {
            let Some(&lane) = sample.lane_of_vector.get(v) else {
                continue;
            };
            let lane = lane as usize;
            let Some(attr) = sample.lane_attributes.get(lane) else {
                continue;
            };
            // A lane's vectors are consecutive; a lane seen again later starts a
            // new run that is not linked to the first.
            if last_lane != Some(lane) && !lanes[lane].nodes.is_empty() {
                lanes[lane].complete = false;
            }
            last_lane = Some(lane);
            if self.node_ctrs.len() == max_nodes {
                self.truncated_nodes += 1;
                lanes[lane].complete = false;
                continue;
            }
            let id = self.node_ctrs.len() as u32;
            if lanes[lane].nodes.is_empty() {
                lanes[lane].complete = true;
            }
            lanes[lane].nodes.push(id);
            self.node_ctrs
                .push([(seg[0] + seg[2]) * 0.5, (seg[1] + seg[3]) * 0.5]);
            self.node_feats.push([seg[2] - seg[0], seg[3] - seg[1]]);
            self.node_meta.push([
                f32::from(u8::from(attr.turn < 0)),
                f32::from(u8::from(attr.turn > 0)),
                f32::from(u8::from(attr.has_traffic_control)),
                f32::from(u8::from(attr.is_intersection)),
            ]);
        }
        lanes
    }
}

/// The nodes of one sample lane, in driving order.
#[derive(Clone, Debug, Default)]
struct LaneNodes {
    nodes: Vec<u32>,
    /// Every vector of the lane is a node (its last node is the lane's end).
    complete: bool,
}

/// Node-level predecessor and successor adjacency lists (`adj[u]` = the nodes
/// `u` reads from), LaneGCN's `get_lane_graph`: within a lane each node's
/// predecessor is the previous node; across lanes a lane's first node reads its
/// predecessor lane's last node, and its last node its successor lane's first.
fn lane_adjacency(sample: &Sample, lanes: &[LaneNodes]) -> (Vec<Vec<u32>>, Vec<Vec<u32>>) {
    let n: usize = lanes.iter().map(|l| l.nodes.len()).sum();
    let (mut pre, mut suc) = (vec![Vec::new(); n], vec![Vec::new(); n]);
    for l in lanes {
        for w in l.nodes.windows(2) {
            pre[w[1] as usize].push(w[0]);
            suc[w[0] as usize].push(w[1]);
        }
    }
    for (li, attr) in sample.lane_attributes.iter().enumerate() {
        let lane = &lanes[li];
        let (Some(&first), Some(&last)) = (lane.nodes.first(), lane.nodes.last()) else {
            continue;
        };
        for &p in &attr.predecessors {
            let other = &lanes[p as usize];
            if other.complete
                && let Some(&end) = other.nodes.last()
            {
                pre[first as usize].push(end);
            }
        }
        if lane.complete {
            for &s in &attr.successors {
                if let Some(&start) = lanes[s as usize].nodes.first() {
                    suc[last as usize].push(start);
                }
            }
        }
    }
    for list in pre.iter_mut().chain(suc.iter_mut()) {
        list.sort_unstable();
        list.dedup();
    }
    (pre, suc)
}

/// Edge lists of `adj`, `adj²`, `adj⁴`, … (`scales` of them): the boolean
/// matrix powers `A^(2^i)`, by repeated squaring of adjacency lists.
pub fn dilate(adj: &[Vec<u32>], nodes: usize, scales: usize) -> Vec<Edges> {
    let mut out = Vec::with_capacity(scales);
    let mut cur: Vec<Vec<u32>> = adj.to_vec();
    cur.resize(nodes, Vec::new());
    for i in 0..scales {
        if i > 0 {
            let mut mark = vec![usize::MAX; nodes];
            cur = (0..nodes)
                .map(|u| {
                    let mut next = Vec::new();
                    for &w in &cur[u] {
                        for &v in &cur[w as usize] {
                            if mark[v as usize] != u {
                                mark[v as usize] = u;
                                next.push(v);
                            }
                        }
                    }
                    next.sort_unstable();
                    next
                })
                .collect();
        }
        let mut e = Edges::default();
        for (u, list) in cur.iter().enumerate() {
            for &v in list {
                e.dst.push(u as u32);
                e.src.push(v);
            }
        }
        out.push(e);
    }
    out
}

/// Left and right edges: each node of a lane with a left (right) neighbour lane
/// reads the nearest node of that lane, its predecessors and its successors
/// (LaneGCN's `preprocess` widens the neighbour set so, for nodes near a lane
/// end) within `radius_m`, if their directions differ by less than 45°.
fn cross_lane_edges(
    sample: &Sample,
    lanes: &[LaneNodes],
    g: &SceneGraph,
    radius_m: f32,
) -> (Edges, Edges) {
    let side = |pick: fn(&prep::LaneAttributes) -> Option<u32>| {
        let mut e = Edges::default();
        for (li, attr) in sample.lane_attributes.iter().enumerate() {
            let Some(other) = pick(attr) else { continue };
            let neighbour = &sample.lane_attributes[other as usize];
            let targets: Vec<u32> = std::iter::once(other)
                .chain(neighbour.predecessors.iter().copied())
                .chain(neighbour.successors.iter().copied())
                .flat_map(|l| lanes[l as usize].nodes.iter().copied())
                .collect();
            for &u in &lanes[li].nodes {
                let p = g.node_ctrs[u as usize];
                let nearest = targets
                    .iter()
                    .map(|&v| (distance(p, g.node_ctrs[v as usize]), v))
                    .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
                if let Some((d, v)) = nearest
                    && d < radius_m
                    && angle_between(g.node_feats[u as usize], g.node_feats[v as usize])
                        < std::f32::consts::FRAC_PI_4
                {
                    e.dst.push(u);
                    e.src.push(v);
                }
            }
        }
        e
    };
    (side(|a| a.left), side(|a| a.right))
}

fn distance(p: [f32; 2], q: [f32; 2]) -> f32 {
    (p[0] - q[0]).hypot(p[1] - q[1])
}

/// Unsigned angle between two vectors' directions, radians in `[0, π]`.
fn angle_between(a: [f32; 2], b: [f32; 2]) -> f32 {
    let d = (a[1].atan2(a[0]) - b[1].atan2(b[0])).abs();
    if d > std::f32::consts::PI {
        (d - 2.0 * std::f32::consts::PI).abs()
    } else {
        d
    }
}

/// Pairs `dst ← src` with `|dst − src| ≤ radius_m`, sorted by (dst, src).
fn pairs_within(dst: &[[f32; 2]], src: &[[f32; 2]], radius_m: f32) -> Edges {
    let r2 = radius_m * radius_m;
    let mut e = Edges::default();
    for (i, p) in dst.iter().enumerate() {
        for (j, q) in src.iter().enumerate() {
            if (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) <= r2 {
                e.dst.push(i as u32);
                e.src.push(j as u32);
            }
        }
    }
    e
}

/// Scene graphs of a batch concatenated into one disjoint graph.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct GraphBatch {
    /// Actors in the batch `N`.
    pub actors: usize,
    /// Lane nodes in the batch `M`.
    pub nodes: usize,
    /// Observed steps `T`.
    pub obs: usize,
    /// Future steps `P`.
    pub pred: usize,
    /// `[N, 3, T]` actor inputs.
    pub actor_features: Vec<f32>,
    /// `[N, 2]` actor positions at the last observed step.
    pub actor_ctrs: Vec<f32>,
    /// `[N, P, 2]` futures.
    pub future: Vec<f32>,
    /// `[N, P]` future known.
    pub has_future: Vec<bool>,
    /// `[M, 2]` node midpoints.
    pub node_ctrs: Vec<f32>,
    /// `[M, 2]` node vectors.
    pub node_feats: Vec<f32>,
    /// `[M, 4]` node attributes.
    pub node_meta: Vec<f32>,
    /// Predecessor and successor edges per scale, then left and right, in the
    /// order of MapNet's weights: `pre_0 … pre_{S−1}, suc_0 … suc_{S−1}, left, right`.
    pub lane_edges: Vec<Edges>,
    /// Map node ← actor.
    pub actor_to_map: Edges,
    /// Actor ← map node.
    pub map_to_actor: Edges,
    /// Actor ← actor.
    pub actor_to_actor: Edges,
    /// `[B]` the focal actor's row of each sample.
    pub focal: Vec<u32>,
}

fn extend_offset(out: &mut Edges, e: &Edges, dst_offset: usize, src_offset: usize) {
    out.dst.extend(e.dst.iter().map(|&d| d + dst_offset as u32));
    out.src.extend(e.src.iter().map(|&s| s + src_offset as u32));
}

impl GraphBatch {
    /// Concatenates `graphs` (all with the same steps and scales).
    pub fn build(graphs: &[&SceneGraph]) -> Self {
        let scales = graphs.first().map_or(0, |g| g.pre.len());
        let mut b = GraphBatch {
            obs: graphs.first().map_or(0, |g| g.obs),
            pred: graphs.first().map_or(0, |g| g.pred),
            lane_edges: vec![Edges::default(); 2 * scales + 2],
            ..GraphBatch::default()
        };
        for g in graphs {
            let (a0, m0) = (b.actors, b.nodes);
            b.focal.push(a0 as u32);
            b.actor_features.extend_from_slice(&g.actor_features);
            b.actor_ctrs.extend(g.actor_ctrs.iter().flatten());
            b.future.extend(g.future.iter().flatten());
            b.has_future.extend_from_slice(&g.has_future);
            b.node_ctrs.extend(g.node_ctrs.iter().flatten());
            b.node_feats.extend(g.node_feats.iter().flatten());
            b.node_meta.extend(g.node_meta.iter().flatten());
            let lane = g.pre.iter().chain(&g.suc).chain([&g.left, &g.right]);
            for (out, e) in b.lane_edges.iter_mut().zip(lane) {
                extend_offset(out, e, m0, m0);
            }
            extend_offset(&mut b.actor_to_map, &g.actor_to_map, m0, a0);
            extend_offset(&mut b.map_to_actor, &g.map_to_actor, a0, m0);
            extend_offset(&mut b.actor_to_actor, &g.actor_to_actor, a0, a0);
            b.actors += g.actors;
            b.nodes += g.nodes();
        }
        b
    }
}
