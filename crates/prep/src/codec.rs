//! The compact byte form of a [`Sample`], what the sample cache stores and a
//! pickled Python `Sample` holds: postcard of a wire struct that drops what
//! a sample repeats, losslessly (`decode(encode(s)) == s` bit for bit,
//! whatever the sample holds; a part that does not have the repetition is
//! stored as it is):
//!
//! - a lane's centerline vectors chain (each starts where the one before
//!   ends), so a lane is stored as its polyline's points and a vector count
//!   (half the floats, no per-vector lane index);
//! - masks are bits, and a track's masked-out entries, (0, 0) by the sample's
//!   contract, are not stored;
//! - candidate reference paths (f64, city frame) start with the points of the
//!   path before them (candidates branch from the same lanes), stored once.

use serde::{Deserialize, Serialize};

use crate::frame::{Frame, Projection};
use crate::normalize::{LaneAttributes, Sample, SampleTransform};

/// One track part (a neighbour's history or future): its mask and values.
#[derive(Serialize, Deserialize)]
enum Masked {
    /// `len` entries, the mask as bits (entry `i` is bit `i % 8` of byte
    /// `i / 8`), the values of the set entries only; the others are (+0, +0).
    Sparse {
        len: u32,
        bits: Vec<u8>,
        values: Vec<[f32; 2]>,
    },
    /// Verbatim (a masked-out entry is not (+0, +0), or the lengths differ).
    Verbatim {
        mask: Vec<bool>,
        values: Vec<[f32; 2]>,
    },
}

/// The neighbours' histories or futures.
#[derive(Serialize, Deserialize)]
enum Tracks {
    /// One part per neighbour.
    Parts(Vec<Masked>),
    /// Verbatim (as many mask rows as value rows is what `Parts` needs).
    Verbatim {
        values: Vec<Vec<[f32; 2]>>,
        masks: Vec<Vec<bool>>,
    },
}

/// The lane vectors.
#[derive(Serialize, Deserialize)]
enum Lanes {
    /// Runs of consecutive vectors of one lane that chain: `(lane, vectors)`
    /// per run, and the runs' points in order (`vectors + 1` per run).
    Chained {
        runs: Vec<(u32, u32)>,
        points: Vec<[f32; 2]>,
    },
    /// Verbatim.
    Verbatim {
        vectors: Vec<[f32; 4]>,
        lane_of_vector: Vec<u32>,
    },
}

/// One candidate path: how many leading points it shares with the path
/// before it, then its other points.
#[derive(Serialize, Deserialize)]
struct PathPoints {
    shared: u32,
    rest: Vec<[f64; 2]>,
}

#[derive(Serialize, Deserialize)]
enum Transform {
    Cartesian {
        origin: [f64; 2],
        heading_rad: f64,
    },
    Frenet {
        paths: Vec<PathPoints>,
        path_lanes: Vec<Vec<i64>>,
        scores: Vec<f64>,
        s_offsets: Vec<f64>,
        fallback: bool,
        projection: Projection,
    },
}

#[derive(Serialize, Deserialize)]
struct Wire {
    scenario_id: String,
    city: String,
    frame: Frame,
    obs_steps: usize,
    pred_steps: usize,
    focal_history: Vec<[f32; 2]>,
    focal_heading: Option<Vec<f32>>,
    focal_future: Option<Vec<[f32; 2]>>,
    neighbour_ids: Vec<String>,
    neighbour_history: Tracks,
    neighbour_future: Tracks,
    lanes: Lanes,
    lane_attributes: Vec<LaneAttributes>,
    transform: Transform,
}

/// `sample` in its compact byte form.
///
/// # Errors
/// Postcard fails to encode (it does not for a sample in memory).
pub fn encode(sample: &Sample) -> Result<Vec<u8>, postcard::Error> {
    let wire = Wire {
        scenario_id: sample.scenario_id.clone(),
        city: sample.city.clone(),
        frame: sample.frame,
        obs_steps: sample.obs_steps,
        pred_steps: sample.pred_steps,
        focal_history: sample.focal_history.clone(),
        focal_heading: sample.focal_heading.clone(),
        focal_future: sample.focal_future.clone(),
        neighbour_ids: sample.neighbour_ids.clone(),
        neighbour_history: masked_parts(&sample.neighbour_history, &sample.neighbour_history_mask),
        neighbour_future: masked_parts(&sample.neighbour_future, &sample.neighbour_future_mask),
        lanes: lanes(&sample.lane_vectors, &sample.lane_of_vector),
        lane_attributes: sample.lane_attributes.clone(),
        transform: match &sample.transform {
            SampleTransform::Cartesian {
                origin,
                heading_rad,
            } => Transform::Cartesian {
                origin: *origin,
                heading_rad: *heading_rad,
            },
            SampleTransform::Frenet {
                paths,
                path_lanes,
                scores,
                s_offsets,
                fallback,
                projection,
            } => Transform::Frenet {
                paths: shared_paths(paths),
                path_lanes: path_lanes.clone(),
                scores: scores.clone(),
                s_offsets: s_offsets.clone(),
                fallback: *fallback,
                projection: *projection,
            },
        },
    };
    postcard::to_stdvec(&wire)
}

/// The sample of [`encode`]'s bytes.
///
/// # Errors
/// The bytes do not decode, or their parts do not fit together (a run or
/// a shared prefix longer than what it refers to), named.
pub fn decode(bytes: &[u8]) -> Result<Sample, String> {
    let w: Wire = postcard::from_bytes(bytes).map_err(|e| e.to_string())?;
    let (neighbour_history, neighbour_history_mask) = unmask_parts(w.neighbour_history)?;
    let (neighbour_future, neighbour_future_mask) = unmask_parts(w.neighbour_future)?;
    let (lane_vectors, lane_of_vector) = unchain(w.lanes)?;
    let transform = match w.transform {
        Transform::Cartesian {
            origin,
            heading_rad,
        } => SampleTransform::Cartesian {
            origin,
            heading_rad,
        },
        Transform::Frenet {
            paths,
            path_lanes,
            scores,
            s_offsets,
            fallback,
            projection,
        } => SampleTransform::Frenet {
            paths: unshare_paths(paths)?,
            path_lanes,
            scores,
            s_offsets,
            fallback,
            projection,
        },
    };
    Ok(Sample {
        scenario_id: w.scenario_id,
        city: w.city,
        frame: w.frame,
        obs_steps: w.obs_steps,
        pred_steps: w.pred_steps,
        focal_history: w.focal_history,
        focal_heading: w.focal_heading,
        focal_future: w.focal_future,
        neighbour_ids: w.neighbour_ids,
        neighbour_history,
        neighbour_history_mask,
        neighbour_future,
        neighbour_future_mask,
        lane_vectors,
        lane_of_vector,
        lane_attributes: w.lane_attributes,
        transform,
    })
}

fn is_zero(p: &[f32; 2]) -> bool {
    p[0].to_bits() == 0 && p[1].to_bits() == 0
}

fn masked_parts(values: &[Vec<[f32; 2]>], masks: &[Vec<bool>]) -> Tracks {
    if values.len() != masks.len() {
        // An inconsistent sample (which the reader's check refuses) as it is.
        return Tracks::Verbatim {
            values: values.to_vec(),
            masks: masks.to_vec(),
        };
    }
    Tracks::Parts(
        values
            .iter()
            .zip(masks)
            .map(|(v, m)| masked(v, m))
            .collect(),
    )
}

fn masked(values: &[[f32; 2]], mask: &[bool]) -> Masked {
    let sparse = values.len() == mask.len()
        && u32::try_from(mask.len()).is_ok()
        && values.iter().zip(mask).all(|(p, &m)| m || is_zero(p));
    if !sparse {
        return Masked::Verbatim {
            mask: mask.to_vec(),
            values: values.to_vec(),
        };
    }
    let mut bits = vec![0u8; mask.len().div_ceil(8)];
    for (i, _) in mask.iter().enumerate().filter(|&(_, &m)| m) {
        bits[i / 8] |= 1 << (i % 8);
    }
    Masked::Sparse {
        len: mask.len() as u32,
        bits,
        values: values
            .iter()
            .zip(mask)
            .filter(|&(_, &m)| m)
            .map(|(p, _)| *p)
            .collect(),
    }
}

type Parts = (Vec<Vec<[f32; 2]>>, Vec<Vec<bool>>);

fn unmask_parts(tracks: Tracks) -> Result<Parts, String> {
    let parts = match tracks {
        Tracks::Verbatim { values, masks } => return Ok((values, masks)),
        Tracks::Parts(parts) => parts,
    };
    let (mut values, mut masks) = (
        Vec::with_capacity(parts.len()),
        Vec::with_capacity(parts.len()),
    );
    for part in parts {
        let (v, m) = match part {
            Masked::Verbatim { mask, values } => (values, mask),
            Masked::Sparse { len, bits, values } => {
                let len = len as usize;
                if bits.len() != len.div_ceil(8) {
                    return Err(format!("a mask of {len} entries in {} bytes", bits.len()));
                }
                let mask: Vec<bool> = (0..len).map(|i| bits[i / 8] >> (i % 8) & 1 == 1).collect();
                let set = mask.iter().filter(|&&m| m).count();
                if set != values.len() {
                    return Err(format!(
                        "{set} set mask entries for {} values",
                        values.len()
                    ));
                }
                let mut given = values.into_iter();
                let full = mask
                    .iter()
                    .map(|&m| {
                        if m {
                            given.next().unwrap_or_default()
                        } else {
                            [0.0; 2]
                        }
                    })
                    .collect();
                (full, mask)
            }
        };
        values.push(v);
        masks.push(m);
    }
    Ok((values, masks))
}

fn lanes(vectors: &[[f32; 4]], lane_of_vector: &[u32]) -> Lanes {
    let verbatim = || Lanes::Verbatim {
        vectors: vectors.to_vec(),
        lane_of_vector: lane_of_vector.to_vec(),
    };
    if vectors.len() != lane_of_vector.len() || u32::try_from(vectors.len()).is_err() {
        return verbatim();
    }
    let same = |a: f32, b: f32| a.to_bits() == b.to_bits();
    let mut runs: Vec<(u32, u32)> = Vec::new();
    let mut points = Vec::with_capacity(vectors.len() + 1);
    for (i, (v, &lane)) in vectors.iter().zip(lane_of_vector).enumerate() {
        let chains = i > 0
            && lane_of_vector[i - 1] == lane
            && same(vectors[i - 1][2], v[0])
            && same(vectors[i - 1][3], v[1]);
        match runs.last_mut() {
            Some(run) if chains => run.1 += 1,
            _ => {
                runs.push((lane, 1));
                points.push([v[0], v[1]]);
            }
        }
        points.push([v[2], v[3]]);
    }
    Lanes::Chained { runs, points }
}

fn unchain(lanes: Lanes) -> Result<(Vec<[f32; 4]>, Vec<u32>), String> {
    match lanes {
        Lanes::Verbatim {
            vectors,
            lane_of_vector,
        } => Ok((vectors, lane_of_vector)),
        Lanes::Chained { runs, points } => {
            let total: usize = runs.iter().map(|r| r.1 as usize).sum();
            if points.len() != total + runs.len() {
                return Err(format!(
                    "{} lane points for {} runs of {total} vectors",
                    points.len(),
                    runs.len()
                ));
            }
            let (mut vectors, mut lane_of_vector) =
                (Vec::with_capacity(total), Vec::with_capacity(total));
            let mut at = 0;
            for (lane, n) in runs {
                for w in points[at..=at + n as usize].windows(2) {
                    vectors.push([w[0][0], w[0][1], w[1][0], w[1][1]]);
                    lane_of_vector.push(lane);
                }
                at += n as usize + 1;
            }
            Ok((vectors, lane_of_vector))
        }
    }
}

fn shared_paths(paths: &[Vec<[f64; 2]>]) -> Vec<PathPoints> {
    let same = |a: &[f64; 2], b: &[f64; 2]| {
        a[0].to_bits() == b[0].to_bits() && a[1].to_bits() == b[1].to_bits()
    };
    paths
        .iter()
        .enumerate()
        .map(|(i, path)| {
            let shared = match i.checked_sub(1) {
                Some(j) => path
                    .iter()
                    .zip(&paths[j])
                    .take_while(|(a, b)| same(a, b))
                    .count(),
                None => 0,
            };
            PathPoints {
                shared: shared as u32,
                rest: path[shared..].to_vec(),
            }
        })
        .collect()
}

fn unshare_paths(paths: Vec<PathPoints>) -> Result<Vec<Vec<[f64; 2]>>, String> {
    let mut out: Vec<Vec<[f64; 2]>> = Vec::with_capacity(paths.len());
    for (i, p) in paths.into_iter().enumerate() {
        let shared = p.shared as usize;
        let before = out.last().map_or(0, Vec::len);
        if shared > before {
            return Err(format!(
                "path {i} shares {shared} points with a path of {before}"
            ));
        }
        let mut path = Vec::with_capacity(shared + p.rest.len());
        if let Some(prev) = out.last() {
            path.extend_from_slice(&prev[..shared]);
        }
        path.extend(p.rest);
        out.push(path);
    }
    Ok(out)
}
