//! Batch builders on hand-made samples: shapes, masks, edge lists, and padding
//! invariance (a sample's entries and edges do not depend on its batch mates).

use models::batch::{self, AgentBatch};
use prep::{LaneAttributes, Sample};

mod support;
use support::sample;

/// A sample with a focal agent on the x axis, `neighbours` agents at `(0, 5 k)`
/// (the second one unobserved at the last step), and `lanes` unit vectors.
fn scene(id: &str, neighbours: usize, lanes: usize) -> Sample {
    let (obs, pred) = (3, 2);
    let line = |y: f32, steps: std::ops::Range<usize>| -> Vec<[f32; 2]> {
        steps.map(|t| [t as f32, y]).collect()
    };
    let mut s = sample(id.into(), line(0.0, 0..obs), line(0.0, obs..obs + pred));
    for k in 1..=neighbours {
        let y = 5.0 * k as f32;
        let mut mask = vec![true; obs];
        if k == 2 {
            mask[obs - 1] = false;
        }
        let mut h = line(y, 0..obs);
        for (p, &m) in h.iter_mut().zip(&mask) {
            if !m {
                *p = [0.0, 0.0];
            }
        }
        s.neighbour_ids.push(format!("n{k}"));
        s.neighbour_history.push(h);
        s.neighbour_history_mask.push(mask);
        s.neighbour_future.push(line(y, obs..obs + pred));
        s.neighbour_future_mask.push(vec![true, k != 1]);
    }
    for v in 0..lanes {
        let x = v as f32;
        s.lane_vectors.push([x, -1.0, x + 1.0, -1.0]);
        s.lane_of_vector.push(0);
    }
    if lanes > 0 {
        s.lane_attributes.push(LaneAttributes {
            lane_id: 7,
            is_intersection: true,
            turn: -1,
            has_traffic_control: false,
            ..LaneAttributes::default()
        });
    }
    s
}

#[test]
fn histories_have_the_padded_shape_and_masks() {
    let (a, b) = (scene("a", 2, 3), scene("b", 0, 0));
    let h = batch::histories(&[&a, &b], 16);
    assert_eq!((h.batch, h.agents, h.steps), (2, 3, 3));
    assert_eq!(h.positions.len(), 2 * 3 * 3 * 2);
    assert_eq!(h.counts, vec![3, 1]);
    assert_eq!(h.offsets, vec![0, 3, 4]);
    assert_eq!(h.nodes(), 4);
    assert_eq!(h.position(0, 0, 2), Some([2.0, 0.0]));
    assert_eq!(h.position(0, 1, 1), Some([1.0, 5.0]));
    assert_eq!(h.position(0, 2, 2), None, "unobserved step is masked");
    assert_eq!(h.position(1, 1, 0), None, "padding is masked");
    assert!(
        (0..3).all(|t| h.positions[2 * h.index(1, 2, t)] == 0.0),
        "padding is zero"
    );
    assert_eq!(h.padded_rows(), vec![0, 1, 2, 3]);
    assert_eq!(h.truncated, 0);
    let capped = batch::histories(&[&a], 2);
    assert_eq!((capped.agents, capped.truncated), (2, 1));
}

#[test]
fn futures_cover_every_agent_with_their_masks() {
    let a = scene("a", 2, 0);
    let f = batch::futures(&[&a], 16);
    assert_eq!((f.agents, f.steps), (3, 2));
    assert_eq!(f.position(0, 0, 1), Some([4.0, 0.0]));
    assert_eq!(
        f.position(0, 1, 1),
        None,
        "neighbour 1 lost at the last step"
    );
    assert_eq!(f.position(0, 2, 1), Some([4.0, 10.0]));
    let mut no_future = scene("b", 0, 0);
    no_future.focal_future = None;
    let g = batch::futures(&[&no_future], 16);
    assert!(g.mask.iter().all(|m| !m), "no future: all masked");
}

#[test]
fn lanes_carry_vectors_attributes_and_masks() {
    let (a, b) = (scene("a", 0, 3), scene("b", 0, 1));
    let l = batch::lanes(&[&a, &b], 16);
    assert_eq!((l.batch, l.vectors), (2, 3));
    assert_eq!(l.vector(0, 2), Some([2.0, -1.0, 3.0, -1.0]));
    assert_eq!(l.vector(1, 1), None);
    assert_eq!(&l.attributes[0..3], &[1.0, -1.0, 0.0]);
    assert_eq!(l.offsets, vec![0, 3, 4]);
}

fn edges_of(e: &batch::Edges) -> Vec<(u32, u32)> {
    e.src.iter().copied().zip(e.dst.iter().copied()).collect()
}

#[test]
fn edge_lists_respect_radius_masks_and_samples() {
    let a = scene("a", 2, 3);
    let h = batch::histories(&[&a], 16);
    // Last step: focal (2, 0), n1 (2, 5), n2 unobserved. Radius 6 m: focal <-> n1.
    let aa = batch::agent_agent_edges(&h, 2, 6.0);
    assert_eq!(edges_of(&aa), vec![(1, 0), (0, 1)]);
    // Step 0: n2 observed at (0, 10): 10 m from the focal agent, 5 m from n1.
    let aa0 = batch::agent_agent_edges(&h, 0, 6.0);
    assert_eq!(edges_of(&aa0), vec![(1, 0), (0, 1), (2, 1), (1, 2)]);
    let l = batch::lanes(&[&a], 16);
    // Lanes run along y = -1 from x = 0 to 3: within 1.5 m of the focal agent only.
    let la = batch::lane_agent_edges(&l, &h, 2, 1.5);
    assert_eq!(edges_of(&la), vec![(0, 0), (1, 0), (2, 0)]);
}

/// A sample's agent positions, lane vectors and edges.
type View = (
    Vec<Option<[f32; 2]>>,
    Vec<Option<[f32; 4]>>,
    Vec<(u32, u32)>,
);

/// `a`'s agents, lanes and edges, read back from a batch with offsets removed.
fn view_of_first(h: &AgentBatch, l: &batch::LaneBatch) -> View {
    let agents = (0..h.counts[0])
        .flat_map(|a| (0..h.steps).map(move |t| (a, t)))
        .map(|(a, t)| h.position(0, a, t))
        .collect();
    let lanes = (0..l.counts[0]).map(|v| l.vector(0, v)).collect();
    let first_nodes = h.offsets[1] as u32;
    let edges = edges_of(&batch::agent_agent_edges(h, 2, 50.0))
        .into_iter()
        .filter(|&(s, d)| s < first_nodes && d < first_nodes)
        .chain(
            edges_of(&batch::lane_agent_edges(l, h, 2, 50.0))
                .into_iter()
                .filter(|&(_, d)| d < first_nodes),
        )
        .collect();
    (agents, lanes, edges)
}

#[test]
fn padding_never_changes_a_sample() {
    let a = scene("a", 1, 2);
    let big = scene("big", 5, 9);
    let alone = view_of_first(&batch::histories(&[&a], 16), &batch::lanes(&[&a], 16));
    let padded = view_of_first(
        &batch::histories(&[&a, &big], 16),
        &batch::lanes(&[&a, &big], 16),
    );
    assert_eq!(alone, padded);
    // And the second sample's edges are its own edges shifted by its offsets.
    let solo = batch::histories(&[&big], 16);
    let pair = batch::histories(&[&a, &big], 16);
    let shift = pair.offsets[1] as u32;
    let expected: Vec<(u32, u32)> = edges_of(&batch::agent_agent_edges(&solo, 2, 50.0))
        .into_iter()
        .map(|(s, d)| (s + shift, d + shift))
        .collect();
    let got: Vec<(u32, u32)> = edges_of(&batch::agent_agent_edges(&pair, 2, 50.0))
        .into_iter()
        .filter(|&(s, _)| s >= shift)
        .collect();
    assert_eq!(got, expected);
}
