//! Generated INTERACTION-format releases: Lanelet2 maps and track files of
//! realistic size, for benchmarks and tests (the real dataset may not be
//! redistributed).
//!
//! Three layouts, one location each: a straight two-lane road with oncoming
//! traffic, a merge with an on-ramp, and a four-arm roundabout with split ring
//! lanelets. Maps are written in lat/lon about INTERACTION's origin (0, 0) with
//! shared nodes at lanelet joins and shared ways between neighbours (some stored
//! against the driving direction, as real maps do). Vehicles drive routes
//! through the lane graph at their own speed with a slow speed wave; a few
//! pedestrians cross. Files are sorted by track, then frame, as the release is.

use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use common::SplitMix64;
use frenet::Point2;

use crate::error::{Result, SceneError};
use crate::geom::midline;
use crate::lanelet2::{GeoOrigin, UtmProjector};

/// What to generate.
#[derive(Clone, Debug, PartialEq)]
pub struct ReleaseSpec {
    /// Track files per location.
    pub files_per_location: usize,
    /// Vehicles per track file.
    pub vehicles_per_file: usize,
    /// Pedestrians per track file (in `pedestrian_tracks_<NNN>.csv`).
    pub pedestrians_per_file: usize,
    /// Recorded duration of each file, seconds.
    pub duration_s: f64,
    /// Seed.
    pub seed: u64,
}

impl Default for ReleaseSpec {
    /// About 100 vehicles over 5 minutes per file, as in the real release.
    fn default() -> Self {
        Self {
            files_per_location: 1,
            vehicles_per_file: 100,
            pedestrians_per_file: 5,
            duration_s: 300.0,
            seed: 1,
        }
    }
}

/// The generated locations, in order.
pub const LOCATIONS: [&str; 3] = ["GEN_USA_Straight", "GEN_DEU_Merge", "GEN_CHN_Roundabout"];

/// What was written.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ReleaseStats {
    /// Vehicle track files written.
    pub track_files: Vec<PathBuf>,
    /// Rows over all track files (vehicles and pedestrians).
    pub rows: usize,
    /// Bytes over all track files.
    pub bytes: usize,
}

/// A lanelet to write: bounds in driving order, local metres.
struct LaneletSpec {
    id: i64,
    left: Vec<Point2>,
    right: Vec<Point2>,
    one_way: bool,
}

/// A layout: its lanelets and the routes (lanelet id sequences) vehicles drive.
struct Layout {
    lanelets: Vec<LaneletSpec>,
    routes: Vec<Vec<i64>>,
    /// Where pedestrians cross: from, to.
    crossing: (Point2, Point2),
}

fn line(from: Point2, to: Point2, n: usize) -> Vec<Point2> {
    (0..=n)
        .map(|k| {
            let t = k as f64 / n as f64;
            Point2::new(from.x + t * (to.x - from.x), from.y + t * (to.y - from.y))
        })
        .collect()
}

fn straight() -> Layout {
    let mut lanelets = Vec::new();
    let seg = 50.0;
    let mut routes = vec![Vec::new(); 3];
    for k in 0..6 {
        let (x0, x1) = (k as f64 * seg, (k + 1) as f64 * seg);
        let y = |v: f64| (Point2::new(x0, v), Point2::new(x1, v));
        for (lane, (lo, hi)) in [(0, (0.0, 3.5)), (1, (3.5, 7.0))] {
            let (a, b) = y(hi);
            let (c, d) = y(lo);
            let id = 100 + 10 * lane + k;
            lanelets.push(LaneletSpec {
                id,
                left: line(a, b, 5),
                right: line(c, d, 5),
                one_way: true,
            });
            routes[lane as usize].push(id);
        }
        // Oncoming lane above, driven -x: its left bound is the y = 7 line.
        let id = 300 + k;
        let (a, b) = y(7.0);
        let (c, d) = y(10.5);
        lanelets.push(LaneletSpec {
            id,
            left: line(b, a, 5),
            right: line(d, c, 5),
            one_way: true,
        });
        routes[2].insert(0, id);
    }
    Layout {
        lanelets,
        routes,
        crossing: (Point2::new(150.0, -4.0), Point2::new(150.0, 14.0)),
    }
}

fn merge() -> Layout {
    let mut lanelets = Vec::new();
    let mut routes = vec![Vec::new(), Vec::new(), Vec::new()];
    for k in 0..6 {
        let (x0, x1) = (k as f64 * 50.0, (k + 1) as f64 * 50.0);
        for (lane, (lo, hi)) in [(0, (0.0, 3.5)), (1, (3.5, 7.0))] {
            let id = 100 + 10 * lane + k;
            lanelets.push(LaneletSpec {
                id,
                left: line(Point2::new(x0, hi), Point2::new(x1, hi), 5),
                right: line(Point2::new(x0, lo), Point2::new(x1, lo), 5),
                one_way: true,
            });
            routes[lane as usize].push(id);
        }
    }
    // The on-ramp: from (0, -30) curving up onto lane 0 at x = 150 (lanelet 103).
    let ramp = |offset: f64| -> Vec<Point2> {
        (0..=12)
            .map(|k| {
                let t = k as f64 / 12.0;
                let x = 150.0 * t;
                // Smooth step from y = -30 to 0.
                let s = t * t * (3.0 - 2.0 * t);
                Point2::new(x, -30.0 * (1.0 - s) + offset)
            })
            .collect()
    };
    lanelets.push(LaneletSpec {
        id: 200,
        left: ramp(3.5),
        right: ramp(0.0),
        one_way: true,
    });
    routes[2] = vec![200, 103, 104, 105];
    Layout {
        lanelets,
        routes,
        crossing: (Point2::new(250.0, -4.0), Point2::new(250.0, 11.0)),
    }
}

fn roundabout() -> Layout {
    let (inner, outer, reach) = (13.0, 17.0, 60.0);
    let at = |r: f64, deg: f64| {
        let a = deg.to_radians();
        Point2::new(r * a.cos(), r * a.sin())
    };
    let arc = |r: f64, k: usize| -> Vec<Point2> {
        (0..=9)
            .map(|j| at(r, 90.0 * k as f64 + 10.0 * j as f64))
            .collect()
    };
    let mut lanelets = Vec::new();
    for k in 0..4 {
        lanelets.push(LaneletSpec {
            id: 40 + k as i64,
            left: arc(inner, k),
            right: arc(outer, k),
            one_way: true,
        });
    }
    for k in 0..4 {
        let deg = 90.0 * k as f64;
        let a = deg.to_radians();
        let (u, v) = ((a.cos(), a.sin()), (-a.sin(), a.cos()));
        let pt =
            |r: f64, lateral: f64| Point2::new(r * u.0 + lateral * v.0, r * u.1 + lateral * v.1);
        // Entry, driving inward on the clockwise side of the arm.
        lanelets.push(LaneletSpec {
            id: 50 + k as i64,
            left: vec![
                pt(reach, -4.0),
                pt(30.0, -4.0),
                pt(22.0, -3.0),
                at(inner, deg),
            ],
            right: vec![
                pt(reach, -0.5),
                pt(30.0, -0.5),
                pt(22.0, -0.3),
                at(outer, deg),
            ],
            one_way: true,
        });
        // Exit, driving outward on the counter-clockwise side.
        lanelets.push(LaneletSpec {
            id: 60 + k as i64,
            left: vec![at(inner, deg), pt(22.0, 3.0), pt(30.0, 4.0), pt(reach, 4.0)],
            right: vec![at(outer, deg), pt(22.0, 0.3), pt(30.0, 0.5), pt(reach, 0.5)],
            one_way: true,
        });
    }
    let mut routes = Vec::new();
    for k in 0..4i64 {
        for m in 1..=3i64 {
            let mut r = vec![50 + k];
            r.extend((0..m).map(|j| 40 + (k + j) % 4));
            r.push(60 + (k + m) % 4);
            routes.push(r);
        }
    }
    Layout {
        lanelets,
        routes,
        crossing: (Point2::new(35.0, -8.0), Point2::new(35.0, 8.0)),
    }
}

/// Writes a Lanelet2 OSM file of `layout` about `origin`. Nodes at the same
/// position (to 1 mm) are one node; a bound already written (in either order)
/// is the same way.
fn write_osm(layout: &Layout, path: &Path) -> Result<()> {
    let projector = UtmProjector::new(GeoOrigin::default())
        .map_err(|e| SceneError::in_file(path, crate::ErrorKind::Invalid(e)))?;
    let mut node_ids: HashMap<(i64, i64), i64> = HashMap::new();
    let mut way_ids: HashMap<Vec<i64>, i64> = HashMap::new();
    let (mut nodes, mut ways, mut rels) = (String::new(), String::new(), String::new());
    let mut next = 1000;
    let mut node = |p: Point2, nodes: &mut String| -> i64 {
        let key = ((p.x * 1e3).round() as i64, (p.y * 1e3).round() as i64);
        *node_ids.entry(key).or_insert_with(|| {
            next += 1;
            let (lat, lon) = projector.inverse(p);
            let _ = writeln!(
                nodes,
                "  <node id='{next}' visible='true' version='1' lat='{lat:.12}' lon='{lon:.12}'/>"
            );
            next
        })
    };
    let mut next_way = 100_000;
    for l in &layout.lanelets {
        let mut bound = |pts: &[Point2], nodes: &mut String, ways: &mut String| -> i64 {
            let ids: Vec<i64> = pts.iter().map(|&p| node(p, nodes)).collect();
            let mut reversed = ids.clone();
            reversed.reverse();
            if let Some(&w) = way_ids.get(&ids).or_else(|| way_ids.get(&reversed)) {
                return w;
            }
            next_way += 1;
            let _ = writeln!(ways, "  <way id='{next_way}' visible='true' version='1'>");
            for n in &ids {
                let _ = writeln!(ways, "    <nd ref='{n}'/>");
            }
            let _ = writeln!(
                ways,
                "    <tag k='type' v='line_thin'/>\n    <tag k='subtype' v='dashed'/>\n  </way>"
            );
            way_ids.insert(ids, next_way);
            next_way
        };
        let left = bound(&l.left, &mut nodes, &mut ways);
        let right = bound(&l.right, &mut nodes, &mut ways);
        let _ = writeln!(
            rels,
            "  <relation id='{}' visible='true' version='1'>\n    <member type='way' ref='{left}' role='left'/>\n    <member type='way' ref='{right}' role='right'/>\n    <tag k='type' v='lanelet'/>\n    <tag k='subtype' v='road'/>\n    <tag k='location' v='urban'/>\n    <tag k='one_way' v='{}'/>\n  </relation>",
            l.id,
            if l.one_way { "yes" } else { "no" }
        );
    }
    let text = format!(
        "<?xml version='1.0' encoding='UTF-8'?>\n<osm version='0.6' generator='frenetshift'>\n{nodes}{ways}{rels}</osm>\n"
    );
    common::write_atomic(path, text.as_bytes())
        .map_err(|e| SceneError::in_file(path, crate::ErrorKind::Io(e.to_string())))
}

/// A route's centerline, joined lanelet by lanelet, with cumulative arc length.
fn route_line(layout: &Layout, route: &[i64]) -> (Vec<Point2>, Vec<f64>) {
    let mut pts: Vec<Point2> = Vec::new();
    for id in route {
        if let Some(l) = layout.lanelets.iter().find(|l| l.id == *id) {
            let c = midline(&l.left, &l.right);
            let skip = usize::from(!pts.is_empty());
            pts.extend(c.into_iter().skip(skip));
        }
    }
    let mut s = vec![0.0];
    for w in pts.windows(2) {
        s.push(s[s.len() - 1] + w[0].distance(w[1]));
    }
    (pts, s)
}

/// Position and heading at arc length `at` along a route.
fn along(pts: &[Point2], s: &[f64], at: f64) -> (Point2, f64) {
    let k = s.partition_point(|&v| v <= at).clamp(1, pts.len() - 1);
    let (a, b) = (pts[k - 1], pts[k]);
    let len = (s[k] - s[k - 1]).max(1e-9);
    let t = ((at - s[k - 1]) / len).clamp(0.0, 1.0);
    (
        Point2::new(a.x + t * (b.x - a.x), a.y + t * (b.y - a.y)),
        (b.y - a.y).atan2(b.x - a.x),
    )
}

/// Writes `dir/maps/<LOCATION>.osm` and
/// `dir/recorded_trackfiles/<LOCATION>/{vehicle,pedestrian}_tracks_<NNN>.csv`
/// for every layout; byte-identical for the same spec.
///
/// # Errors
/// A file that cannot be written.
pub fn write_release(dir: &Path, spec: &ReleaseSpec) -> Result<ReleaseStats> {
    let mut stats = ReleaseStats::default();
    let maps = dir.join("maps");
    std::fs::create_dir_all(&maps).map_err(|e| SceneError::io(&maps, &e))?;
    let frames = (spec.duration_s * 10.0).round().max(1.0) as i64;
    for (li, (location, layout)) in LOCATIONS
        .iter()
        .zip([straight(), merge(), roundabout()])
        .enumerate()
    {
        write_osm(&layout, &maps.join(format!("{location}.osm")))?;
        let tracks = dir.join("recorded_trackfiles").join(location);
        std::fs::create_dir_all(&tracks).map_err(|e| SceneError::io(&tracks, &e))?;
        let lines: Vec<(Vec<Point2>, Vec<f64>)> = layout
            .routes
            .iter()
            .map(|r| route_line(&layout, r))
            .collect();
        for file in 0..spec.files_per_location {
            let mut rng = SplitMix64::new(
                spec.seed ^ ((li as u64 + 1) << 32) ^ (file as u64).wrapping_mul(0x9E37_79B9),
            );
            let mut v = String::from(
                "track_id,frame_id,timestamp_ms,agent_type,x,y,vx,vy,psi_rad,length,width\n",
            );
            for id in 1..=spec.vehicles_per_file {
                let (pts, s) = &lines[rng.range(0, lines.len() - 1)];
                let total = s[s.len() - 1];
                let speed = rng.uniform(6.0, 12.0);
                let (wave, period) = (rng.uniform(0.0, 1.5), rng.uniform(6.0, 15.0));
                let truck = rng.unit() < 0.08;
                let (length, width) = if truck {
                    (9.5, 2.5)
                } else {
                    (rng.uniform(4.2, 5.0), 1.8)
                };
                let first = rng.range(1, frames.max(2) as usize - 1) as i64;
                let lateral = rng.uniform(-0.3, 0.3);
                let (mut at, mut frame) = (0.0, first);
                while at <= total && frame <= frames {
                    let t = (frame - first) as f64 * 0.1;
                    let v_now = speed + wave * (std::f64::consts::TAU * t / period).sin();
                    let (p, h) = along(pts, s, at);
                    let (x, y) = (p.x - lateral * h.sin(), p.y + lateral * h.cos());
                    let _ = writeln!(
                        v,
                        "{id},{frame},{},{},{x:.3},{y:.3},{:.3},{:.3},{h:.3},{length:.2},{width:.2}",
                        frame * 100,
                        if truck { "truck" } else { "car" },
                        v_now * h.cos(),
                        v_now * h.sin()
                    );
                    stats.rows += 1;
                    at += v_now * 0.1;
                    frame += 1;
                }
            }
            let mut p = String::from("track_id,frame_id,timestamp_ms,agent_type,x,y,vx,vy\n");
            let (from, to) = layout.crossing;
            for id in 1..=spec.pedestrians_per_file {
                let first = rng.range(1, frames.max(2) as usize - 1) as i64;
                let speed = rng.uniform(1.0, 1.6);
                let total = from.distance(to);
                let (ux, uy) = ((to.x - from.x) / total, (to.y - from.y) / total);
                let mut frame = first;
                let mut at = 0.0;
                while at <= total && frame <= frames {
                    let _ = writeln!(
                        p,
                        "P{id},{frame},{},pedestrian/bicycle,{:.3},{:.3},{:.3},{:.3}",
                        frame * 100,
                        from.x + ux * at,
                        from.y + uy * at,
                        speed * ux,
                        speed * uy
                    );
                    stats.rows += 1;
                    at += speed * 0.1;
                    frame += 1;
                }
            }
            let vehicle_file = tracks.join(format!("vehicle_tracks_{file:03}.csv"));
            for (path, text) in [
                (vehicle_file.clone(), &v),
                (tracks.join(format!("pedestrian_tracks_{file:03}.csv")), &p),
            ] {
                common::write_atomic(&path, text.as_bytes())
                    .map_err(|e| SceneError::in_file(&path, crate::ErrorKind::Io(e.to_string())))?;
                stats.bytes += text.len();
            }
            stats.track_files.push(vehicle_file);
        }
    }
    Ok(stats)
}
