//! Lanelet2 maps (OSM XML), as shipped with the INTERACTION dataset and by
//! Lanelet2 itself: nodes in lat/lon, ways (line strings), `type=lanelet`
//! relations with a `left` and a `right` way, regulatory elements.
//!
//! **Projection.** Nodes are projected as Lanelet2's `UtmProjector` does: UTM in
//! the zone of the origin for every node (never the node's own zone), minus the
//! origin's UTM coordinates, so the origin is `(0, 0)` in metres. INTERACTION's
//! maps use the origin (0, 0); other maps name theirs ([`GeoOrigin`]). Northing is
//! kept continuous across the equator (no 10,000 km false-northing jump for the
//! nodes of an INTERACTION map that lie just south of latitude 0).
//!
//! **Lanelets to lanes.** Only drivable subtypes become lanes (`road`,
//! `highway`, `play_street`, `emergency_lane`: vehicle lanes; `bus_lane`: bus;
//! `bicycle_lane`: bike, as Argoverse 2 keeps bike lanes). Crosswalks, walkways,
//! stairs, rails and every other subtype become [`MapFeature`]s, as do
//! multipolygon areas, stop lines and traffic lights/signs.
//! - A bound may be several ways (the INTERACTION release has lanelets with
//!   three `right` members): they are chained in member order into one line
//!   string, each turned where needed so that it starts where the chain ends;
//!   ways that share no end node are an error naming the lanelet and the ways.
//! - Every node must lie within [`MAX_NODE_OFFSET_M`] (and
//!   [`MAX_NODE_LON_OFFSET_DEG`] of longitude) of the origin: farther, the
//!   origin is wrong for the map, and the error names the node.
//! - The bounds may be stored in either direction: the right bound is turned to
//!   run the way the left one does, and if the left bound then lies to the right
//!   of the direction of travel, both are reversed. The centerline is the mean of
//!   the two bounds resampled by arc length (as for CommonRoad).
//! - `one_way=no` (or `false`) on a drivable lanelet gives a second lane, driven
//!   the other way, with id `id + REVERSED_ID_OFFSET` (negative ids: minus).
//! - Successor: the last nodes of one lane's two bounds are the first nodes of
//!   the other's (Lanelet2's `follows`). Left/right neighbour: a shared bound way
//!   run in the same direction (an oncoming lane is not a neighbour); for a
//!   chained bound, the lane sharing the most of its ways.
//! - A lane has a traffic control when one of its regulatory elements is a
//!   traffic light, a traffic sign other than a speed limit, an all-way stop, or a
//!   right-of-way element that lists the lanelet among those that yield.
//!   `turn_direction` tags (Autoware's) are honoured; Lanelet2 has no
//!   intersection tag, so `is_intersection` stays false.
//! - Elements with `action='delete'` (JOSM) are skipped.

use std::collections::{BTreeMap, HashMap, HashSet};
use std::path::Path;

use frenet::Point2;
use roxmltree::Node;

use crate::error::{ErrorKind, Result, SceneError};
use crate::geom::midline;
use crate::input::read_text;
use crate::map::{LaneMap, LaneType, MapFeature, RawLane, TurnDirection};

/// Offset added to a lanelet's id for the lane driven against its stored
/// direction (bidirectional lanelets, `one_way=no`).
pub const REVERSED_ID_OFFSET: i64 = 1 << 40;

/// The geographic origin of a map's local frame, degrees (WGS84).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct GeoOrigin {
    /// Latitude, degrees north.
    pub lat_deg: f64,
    /// Longitude, degrees east.
    pub lon_deg: f64,
}

impl Default for GeoOrigin {
    /// INTERACTION's origin, (0, 0).
    fn default() -> Self {
        Self {
            lat_deg: 0.0,
            lon_deg: 0.0,
        }
    }
}

impl std::str::FromStr for GeoOrigin {
    type Err = String;
    /// Parses `LAT,LON` in degrees.
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        let (lat, lon) = s
            .split_once(',')
            .ok_or_else(|| format!("'{s}': expected LAT,LON in degrees"))?;
        let parse = |t: &str, what: &str| -> std::result::Result<f64, String> {
            t.trim()
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| format!("'{s}': {what} '{t}' is not a number"))
        };
        let origin = Self {
            lat_deg: parse(lat, "latitude")?,
            lon_deg: parse(lon, "longitude")?,
        };
        UtmProjector::new(origin)?;
        Ok(origin)
    }
}

/// UTM projection about an origin, as Lanelet2's `UtmProjector`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UtmProjector {
    origin: GeoOrigin,
    zone: u8,
    easting0_m: f64,
    northing0_m: f64,
}

/// Latitudes UTM covers, degrees.
const UTM_LAT_RANGE: std::ops::RangeInclusive<f64> = -80.0..=84.0;

/// Farthest a map node may lie from the origin along either axis of the local
/// frame, metres (500 km): a UTM zone is 6° wide (668 km at the equator), and
/// the projection about the origin's zone is only a faithful map within about
/// that reach. A node beyond it means a wrong `--origin` (or a wrong node).
pub const MAX_NODE_OFFSET_M: f64 = 500_000.0;

/// Largest difference of longitude between a node and the origin, degrees
/// (one UTM zone's width): beyond it the transverse Mercator series of the
/// origin's zone are not a usable map at all, whatever they return.
pub const MAX_NODE_LON_OFFSET_DEG: f64 = 6.0;

impl UtmProjector {
    /// A projector about `origin`, in the origin's standard UTM zone.
    ///
    /// # Errors
    /// An origin outside UTM's latitudes (80 S to 84 N) or longitudes.
    pub fn new(origin: GeoOrigin) -> std::result::Result<Self, String> {
        if !UTM_LAT_RANGE.contains(&origin.lat_deg) || !(-180.0..=180.0).contains(&origin.lon_deg) {
            return Err(format!(
                "origin ({}, {}) is outside UTM (latitude 80 S to 84 N, longitude -180 to 180)",
                origin.lat_deg, origin.lon_deg
            ));
        }
        let zone = utm::lat_lon_to_zone_number(origin.lat_deg, origin.lon_deg);
        let (easting0_m, northing0_m) = raw_utm(origin.lat_deg, origin.lon_deg, zone);
        Ok(Self {
            origin,
            zone,
            easting0_m,
            northing0_m,
        })
    }

    /// The UTM zone every point is projected in.
    pub fn zone(&self) -> u8 {
        self.zone
    }

    /// Local `(x, y)` in metres of a point at `lat_deg`, `lon_deg`: east and north
    /// of the origin along the UTM grid.
    pub fn forward(&self, lat_deg: f64, lon_deg: f64) -> Point2 {
        let (e, n) = raw_utm(lat_deg, lon_deg, self.zone);
        Point2::new(e - self.easting0_m, n - self.northing0_m)
    }
}

impl UtmProjector {
    /// [`UtmProjector::forward`] for a map node, refusing a point too far from
    /// the origin for the projection to be a map: more than
    /// [`MAX_NODE_LON_OFFSET_DEG`] of longitude or [`MAX_NODE_OFFSET_M`] along
    /// either axis from it.
    ///
    /// # Errors
    /// The point is too far from the origin (the message gives its lat/lon, the
    /// origin and the distance).
    pub fn local(&self, lat_deg: f64, lon_deg: f64) -> std::result::Result<Point2, String> {
        let (olat, olon) = self.origin_lat_lon();
        // Longitude difference wrapped to (-180, 180]: 179 and -179 are 2° apart.
        let mut dlon = (lon_deg - olon) % 360.0;
        if dlon > 180.0 {
            dlon -= 360.0;
        } else if dlon <= -180.0 {
            dlon += 360.0;
        }
        let too_far = |how: String| {
            format!(
                "lat {lat_deg}, lon {lon_deg} is {how} from the origin ({olat}, {olon}): a map's \
                 nodes must lie within {} km of the origin (a UTM zone's reach); is the origin \
                 (--origin LAT,LON) right for this map?",
                MAX_NODE_OFFSET_M / 1e3
            )
        };
        if dlon.abs() > MAX_NODE_LON_OFFSET_DEG {
            return Err(too_far(format!(
                "{:.3}° of longitude (more than {MAX_NODE_LON_OFFSET_DEG}°)",
                dlon.abs()
            )));
        }
        let p = self.forward(lat_deg, lon_deg);
        if !(p.x.abs() <= MAX_NODE_OFFSET_M && p.y.abs() <= MAX_NODE_OFFSET_M) {
            return Err(too_far(format!(
                "{:.0} km east and {:.0} km north",
                p.x / 1e3,
                p.y / 1e3
            )));
        }
        Ok(p)
    }

    /// Latitude and longitude (degrees) of local point `p`: the inverse of
    /// [`UtmProjector::forward`], by Newton steps on it (to well under a
    /// millimetre within hundreds of kilometres of the origin).
    pub fn inverse(&self, p: Point2) -> (f64, f64) {
        let origin_lat = self.origin_lat_lon().0;
        let mut lat = origin_lat + p.y / 110_574.0;
        let mut lon = self.origin_lat_lon().1 + p.x / (111_320.0 * origin_lat.to_radians().cos());
        for _ in 0..6 {
            let f = self.forward(lat, lon);
            let (ex, ey) = (p.x - f.x, p.y - f.y);
            if ex.abs() < 1e-7 && ey.abs() < 1e-7 {
                break;
            }
            let h = 1e-6;
            let (fa, fo) = (self.forward(lat + h, lon), self.forward(lat, lon + h));
            let (a, b) = ((fo.x - f.x) / h, (fa.x - f.x) / h);
            let (c, d) = ((fo.y - f.y) / h, (fa.y - f.y) / h);
            let det = a * d - b * c;
            if det.abs() < 1e-12 {
                break;
            }
            lon += (d * ex - b * ey) / det;
            lat += (a * ey - c * ex) / det;
        }
        (lat, lon)
    }

    fn origin_lat_lon(&self) -> (f64, f64) {
        (self.origin.lat_deg, self.origin.lon_deg)
    }
}

/// UTM easting and a northing without the southern false northing (continuous
/// across the equator), metres.
fn raw_utm(lat_deg: f64, lon_deg: f64, zone: u8) -> (f64, f64) {
    let (northing, easting, _) = utm::to_utm_wgs84(lat_deg, lon_deg, zone);
    // The crate adds 10,000 km south of (and at) the equator.
    let northing = if lat_deg > 0.0 {
        northing
    } else {
        northing - 10_000_000.0
    };
    (easting, northing)
}

/// What a Lanelet2 map held, and what became of it.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct LaneletSummary {
    /// Nodes, ways and relations read.
    pub nodes: usize,
    /// Ways read.
    pub ways: usize,
    /// Relations read.
    pub relations: usize,
    /// `type=lanelet` relations.
    pub lanelets: usize,
    /// Lanelets per subtype: `[total, drivable]`.
    pub lanelets_by_subtype: BTreeMap<String, [usize; 2]>,
    /// Lanes made (bidirectional lanelets give two).
    pub lanes: usize,
    /// Drivable lanelets with `one_way=no`.
    pub bidirectional: usize,
    /// Lanelets whose bounds had to be turned to run one way.
    pub reoriented: usize,
    /// Regulatory elements per subtype.
    pub regulatory_elements: BTreeMap<String, usize>,
    /// Lanes with a traffic control.
    pub controlled_lanes: usize,
    /// References from lanelets to regulatory elements that are not in the file.
    pub missing_regulatory_refs: usize,
    /// Map features kept (crosswalks, areas, stop lines, ...).
    pub features: usize,
}

/// A Lanelet2 map read into lanes.
#[derive(Debug)]
pub struct LaneletMap {
    /// The lanes, lane graph and features.
    pub map: LaneMap,
    /// What was read and what became of it.
    pub summary: LaneletSummary,
}

/// Lanelet subtypes that become lanes, with the lane type.
fn drivable(subtype: &str) -> Option<LaneType> {
    match subtype {
        "road" | "highway" | "play_street" | "emergency_lane" => Some(LaneType::Vehicle),
        "bus_lane" => Some(LaneType::Bus),
        "bicycle_lane" => Some(LaneType::Bike),
        _ => None,
    }
}

fn tags<'a>(n: Node<'a, '_>) -> HashMap<&'a str, &'a str> {
    n.children()
        .filter(|c| c.has_tag_name("tag"))
        .filter_map(|c| Some((c.attribute("k")?, c.attribute("v")?)))
        .collect()
}

/// A lanelet bound after orientation: its ways in driving order, each with
/// whether it is run against its stored order (one way, or several chained end
/// to end), and its nodes and points in driving order.
#[derive(Clone, Debug)]
struct Bound {
    ways: Vec<(i64, bool)>,
    nodes: Vec<i64>,
    points: Vec<Point2>,
}

impl Bound {
    fn reverse(&mut self) {
        self.ways.reverse();
        for w in &mut self.ways {
            w.1 = !w.1;
        }
        self.nodes.reverse();
        self.points.reverse();
    }
}

/// Chains the ways of one bound, in member order, into one line string: each
/// next way is turned where needed so that its first node is the chain's last
/// (the first way too, where only its first node meets the second way). A
/// junction node is kept once. `ways` gives each way's (id, nodes, points);
/// `Err` names the first two consecutive ways that share no end node.
fn chain(ways: &[(i64, &[i64], &[Point2])]) -> std::result::Result<Bound, (i64, i64)> {
    let mut bound = Bound {
        ways: Vec::with_capacity(ways.len()),
        nodes: Vec::new(),
        points: Vec::new(),
    };
    let Some(&(first, nodes, points)) = ways.first() else {
        return Ok(bound);
    };
    bound.ways.push((first, false));
    bound.nodes.extend_from_slice(nodes);
    bound.points.extend_from_slice(points);
    for (k, &(id, nodes, points)) in ways.iter().enumerate().skip(1) {
        let ends = |n: &[i64]| (n.first().copied(), n.last().copied());
        let (head, tail) = ends(nodes);
        let (start, end) = ends(&bound.nodes);
        if k == 1 && end != head && end != tail && (start == head || start == tail) {
            // Only the first way's start meets the second way: run it the other way.
            bound.reverse();
        }
        let end = bound.nodes.last().copied();
        let forward = if end == head {
            true
        } else if end == tail {
            false
        } else {
            return Err((ways[k - 1].0, id));
        };
        bound.ways.push((id, !forward));
        if forward {
            bound.nodes.extend(nodes.iter().skip(1));
            bound.points.extend(points.iter().skip(1));
        } else {
            bound.nodes.extend(nodes.iter().rev().skip(1));
            bound.points.extend(points.iter().rev().skip(1));
        }
    }
    Ok(bound)
}

struct DirectedLane {
    raw: RawLane,
    left: Bound,
    right: Bound,
}

/// Reads a Lanelet2 OSM file, projecting about `origin`, into a lane map named
/// `name` (INTERACTION: the location).
///
/// # Errors
/// Malformed XML; a node without a numeric `lat`/`lon`, or one too far from
/// `origin` for its UTM zone ([`UtmProjector::local`], naming the node); a way
/// referring to a missing node; a lanelet without a `left` or a `right` way,
/// with a missing member way (named by the relation id), with bound ways that
/// do not chain (naming the lanelet and the ways), or with a bound way of fewer
/// than two points; an origin outside UTM.
pub fn read_map(path: &Path, origin: GeoOrigin, name: &str) -> Result<LaneletMap> {
    let text = read_text(path)?;
    let doc = crate::xml::parse(path, &text)?;
    let lines = crate::xml::Lines::new(&text);
    let root = doc.root_element();
    let at = |n: Node, kind: ErrorKind| SceneError::at_line(path, lines.of(n), kind);
    if root.tag_name().name() != "osm" {
        return Err(at(
            root,
            ErrorKind::Unknown {
                what: "root element (a Lanelet2 map is <osm>)",
                name: root.tag_name().name().to_string(),
            },
        ));
    }
    let projector =
        UtmProjector::new(origin).map_err(|e| SceneError::in_file(path, ErrorKind::Invalid(e)))?;
    let id_of = |n: Node, attr: &str| -> Result<i64> {
        let t = n
            .attribute(attr)
            .ok_or_else(|| at(n, ErrorKind::MissingColumn(attr.to_string())))?;
        t.trim().parse().map_err(|_| {
            at(
                n,
                ErrorKind::BadNumber {
                    column: attr.to_string(),
                    value: t.to_string(),
                },
            )
        })
    };
    let live = |n: &Node| n.attribute("action") != Some("delete");
    let mut summary = LaneletSummary::default();

    let mut nodes: HashMap<i64, Point2> = HashMap::new();
    for n in root
        .children()
        .filter(|n| n.has_tag_name("node") && live(n))
    {
        let id = id_of(n, "id")?;
        let coord = |attr: &str, range: std::ops::RangeInclusive<f64>| -> Result<f64> {
            let t = n
                .attribute(attr)
                .ok_or_else(|| at(n, ErrorKind::MissingColumn(attr.to_string())))?;
            let v: f64 = t.trim().parse().map_err(|_| {
                at(
                    n,
                    ErrorKind::BadNumber {
                        column: attr.to_string(),
                        value: t.to_string(),
                    },
                )
            })?;
            if range.contains(&v) {
                Ok(v)
            } else {
                Err(at(
                    n,
                    ErrorKind::OutOfRange {
                        column: attr.to_string(),
                        value: v,
                        range: format!("{}..={}", range.start(), range.end()),
                    },
                ))
            }
        };
        let (lat, lon) = (coord("lat", UTM_LAT_RANGE)?, coord("lon", -180.0..=180.0)?);
        let p = projector
            .local(lat, lon)
            .map_err(|why| at(n, ErrorKind::Invalid(format!("node {id}: {why}"))))?;
        if nodes.insert(id, p).is_some() {
            return Err(at(
                n,
                ErrorKind::DuplicateId {
                    what: "node",
                    id: id.to_string(),
                },
            ));
        }
    }
    summary.nodes = nodes.len();
    // Maps that keep their geometry in `local_x` / `local_y` tags (an Autoware
    // extension) may carry placeholder lat/lon: every node then lands on one
    // spot, and every lane would have zero length.
    if nodes.len() >= 2 {
        let mut points = nodes.values();
        let first = *points.next().unwrap_or(&Point2::new(0.0, 0.0));
        if points.all(|p| p.distance(first) < 1e-3) {
            let local = root
                .descendants()
                .any(|t| t.has_tag_name("tag") && t.attribute("k") == Some("local_x"));
            let hint = if local {
                "; its nodes have local_x / local_y tags, which Lanelet2's own reader ignores \
                 too: write those coordinates into lat / lon"
            } else {
                ""
            };
            return Err(SceneError::in_file(
                path,
                ErrorKind::Invalid(format!(
                    "all {} nodes project to one point (lat / lon are placeholders?){hint}",
                    nodes.len()
                )),
            ));
        }
    }

    struct Way<'a> {
        nodes: Vec<i64>,
        points: Vec<Point2>,
        tags: HashMap<&'a str, &'a str>,
    }
    let mut ways: HashMap<i64, Way> = HashMap::new();
    for w in root.children().filter(|n| n.has_tag_name("way") && live(n)) {
        let id = id_of(w, "id")?;
        let mut ids = Vec::new();
        let mut points = Vec::new();
        for nd in w.children().filter(|c| c.has_tag_name("nd")) {
            let r = id_of(nd, "ref")?;
            let p = nodes.get(&r).ok_or_else(|| {
                at(
                    nd,
                    ErrorKind::Dangling {
                        what: "way",
                        id: format!("{r} (node of way {id})"),
                    },
                )
            })?;
            ids.push(r);
            points.push(*p);
        }
        let way = Way {
            nodes: ids,
            points,
            tags: tags(w),
        };
        if ways.insert(id, way).is_some() {
            return Err(at(
                w,
                ErrorKind::DuplicateId {
                    what: "way",
                    id: id.to_string(),
                },
            ));
        }
    }
    summary.ways = ways.len();

    let relations: Vec<Node> = root
        .children()
        .filter(|n| n.has_tag_name("relation") && live(n))
        .collect();
    summary.relations = relations.len();
    let mut features = Vec::new();

    // Regulatory elements first: which lanelets yield under a right-of-way rule.
    struct Regulatory {
        subtype: String,
        yielding: HashSet<i64>,
    }
    let mut regulatory: HashMap<i64, Regulatory> = HashMap::new();
    for r in &relations {
        let t = tags(*r);
        if t.get("type") != Some(&"regulatory_element") {
            continue;
        }
        let subtype = t.get("subtype").copied().unwrap_or("").to_string();
        *summary
            .regulatory_elements
            .entry(subtype.clone())
            .or_default() += 1;
        let mut yielding = HashSet::new();
        for m in r.children().filter(|c| c.has_tag_name("member")) {
            let role = m.attribute("role").unwrap_or("");
            if role == "yield" {
                yielding.insert(id_of(m, "ref")?);
            }
            if m.attribute("type") == Some("way")
                && matches!(role, "ref_line" | "refers")
                && let Some(way) = ways.get(&id_of(m, "ref")?)
            {
                let kind = match role {
                    "ref_line" => "stop_line".to_string(),
                    _ => way
                        .tags
                        .get("type")
                        .copied()
                        .unwrap_or(&subtype)
                        .to_string(),
                };
                features.push(MapFeature {
                    id: id_of(m, "ref")?,
                    kind,
                    points: way.points.clone(),
                    closed: false,
                });
            }
        }
        regulatory.insert(id_of(*r, "id")?, Regulatory { subtype, yielding });
    }

    let mut directed: Vec<DirectedLane> = Vec::new();
    for r in &relations {
        let t = tags(*r);
        let id = id_of(*r, "id")?;
        let record = || format!("relation {id} (line {})", lines.of(*r));
        match t.get("type").copied() {
            Some("lanelet") => {}
            Some("multipolygon") => {
                for m in r.children().filter(|c| c.has_tag_name("member")) {
                    if m.attribute("role") == Some("outer")
                        && let Some(way) = ways.get(&id_of(m, "ref")?)
                    {
                        features.push(MapFeature {
                            id,
                            kind: t.get("subtype").copied().unwrap_or("area").to_string(),
                            points: way.points.clone(),
                            closed: true,
                        });
                    }
                }
                continue;
            }
            _ => continue,
        }
        summary.lanelets += 1;
        let subtype = t.get("subtype").copied().unwrap_or("road");
        let lane_type = drivable(subtype);
        summary
            .lanelets_by_subtype
            .entry(subtype.to_string())
            .or_default()[0] += 1;
        let bound = |role: &str| -> Result<Bound> {
            let members: Vec<Node> = r
                .children()
                .filter(|c| c.has_tag_name("member") && c.attribute("role") == Some(role))
                .collect();
            if members.is_empty() {
                return Err(SceneError::at_record(
                    path,
                    record(),
                    ErrorKind::Invalid(format!("lanelet has no '{role}' member, need at least 1")),
                ));
            }
            let mut parts: Vec<(i64, &[i64], &[Point2])> = Vec::with_capacity(members.len());
            for m in &members {
                let way_id = id_of(*m, "ref")?;
                let way = ways.get(&way_id).ok_or_else(|| {
                    SceneError::at_record(
                        path,
                        record(),
                        ErrorKind::Dangling {
                            what: "lanelet",
                            id: format!("{way_id} ({role} way)"),
                        },
                    )
                })?;
                if way.points.len() < 2 {
                    return Err(SceneError::at_record(
                        path,
                        record(),
                        ErrorKind::Invalid(format!(
                            "{role} way {way_id} has {} point(s), need 2",
                            way.points.len()
                        )),
                    ));
                }
                parts.push((way_id, &way.nodes, &way.points));
            }
            chain(&parts).map_err(|(a, b)| {
                let all: Vec<String> = parts.iter().map(|p| p.0.to_string()).collect();
                SceneError::at_record(
                    path,
                    record(),
                    ErrorKind::Invalid(format!(
                        "lanelet {id}: its {} '{role}' ways ({}) do not chain: way {a} and \
                         way {b} share no end node",
                        parts.len(),
                        all.join(", ")
                    )),
                )
            })
        };
        let (mut left, mut right) = (bound("left")?, bound("right")?);
        let Some(lane_type) = lane_type else {
            let mut outline = left.points.clone();
            outline.extend(right.points.iter().rev());
            features.push(MapFeature {
                id,
                kind: subtype.to_string(),
                points: outline,
                closed: true,
            });
            continue;
        };
        summary
            .lanelets_by_subtype
            .entry(subtype.to_string())
            .or_default()[1] += 1;
        if orient(&mut left, &mut right) {
            summary.reoriented += 1;
        }
        let mut controlled = false;
        for m in r.children().filter(|c| {
            c.has_tag_name("member") && c.attribute("role") == Some("regulatory_element")
        }) {
            match regulatory.get(&id_of(m, "ref")?) {
                None => summary.missing_regulatory_refs += 1,
                Some(reg) => {
                    controlled |= match reg.subtype.as_str() {
                        "traffic_light" | "all_way_stop" => true,
                        "traffic_sign" => true,
                        "right_of_way" => reg.yielding.contains(&id),
                        _ => false,
                    };
                }
            }
        }
        let turn = match t.get("turn_direction").copied() {
            Some("left") => TurnDirection::Left,
            Some("right") => TurnDirection::Right,
            _ => TurnDirection::None,
        };
        let lane = |id: i64, left: Bound, right: Bound| DirectedLane {
            raw: RawLane {
                left_boundary: Some(left.points.clone()),
                right_boundary: Some(right.points.clone()),
                turn_direction: turn,
                has_traffic_control: controlled,
                lane_type,
                ..RawLane::new(id, midline(&left.points, &right.points))
            },
            left,
            right,
        };
        let two_way = matches!(t.get("one_way").copied(), Some("no" | "false"));
        if two_way {
            summary.bidirectional += 1;
            let (mut back_left, mut back_right) = (right.clone(), left.clone());
            back_left.reverse();
            back_right.reverse();
            let back_id = if id >= 0 {
                id + REVERSED_ID_OFFSET
            } else {
                id - REVERSED_ID_OFFSET
            };
            directed.push(lane(back_id, back_left, back_right));
        }
        directed.push(lane(id, left, right));
    }

    // Lane graph: successors by shared end nodes, neighbours by shared bound
    // ways run in the same direction (every way of a chained bound is indexed).
    let mut by_start: HashMap<(i64, i64), Vec<usize>> = HashMap::new();
    let mut by_right: HashMap<(i64, bool), Vec<usize>> = HashMap::new();
    let mut by_left: HashMap<(i64, bool), Vec<usize>> = HashMap::new();
    for (i, d) in directed.iter().enumerate() {
        by_start
            .entry((d.left.nodes[0], d.right.nodes[0]))
            .or_default()
            .push(i);
        for &w in &d.right.ways {
            by_right.entry(w).or_default().push(i);
        }
        for &w in &d.left.ways {
            by_left.entry(w).or_default().push(i);
        }
    }
    let ids: Vec<i64> = directed.iter().map(|d| d.raw.id).collect();
    let mut successors: Vec<Vec<i64>> = vec![Vec::new(); directed.len()];
    let mut predecessors: Vec<Vec<i64>> = vec![Vec::new(); directed.len()];
    for (i, d) in directed.iter().enumerate() {
        let end = (
            *d.left.nodes.last().unwrap_or(&d.left.nodes[0]),
            *d.right.nodes.last().unwrap_or(&d.right.nodes[0]),
        );
        for &j in by_start.get(&end).into_iter().flatten() {
            // A lane and its own reverse share their ends; that is no route.
            if j != i && !same_lanelet(ids[i], ids[j]) {
                successors[i].push(ids[j]);
                predecessors[j].push(ids[i]);
            }
        }
    }
    // The neighbour is the other lane sharing the most of this bound's ways
    // (one for single-way bounds); ties go to the first in file order.
    let neighbour = |index: &HashMap<(i64, bool), Vec<usize>>, b: &Bound, me: usize| {
        let mut shared: Vec<(usize, usize)> = Vec::new();
        for j in b.ways.iter().filter_map(|w| index.get(w)).flatten() {
            if *j == me {
                continue;
            }
            match shared.iter_mut().find(|(k, _)| k == j) {
                Some((_, n)) => *n += 1,
                None => shared.push((*j, 1)),
            }
        }
        shared
            .iter()
            .max_by(|a, b| a.1.cmp(&b.1).then(b.0.cmp(&a.0)))
            .map(|&(j, _)| ids[j])
    };
    let mut lanes = Vec::with_capacity(directed.len());
    for (i, d) in directed.iter().enumerate() {
        let mut raw = d.raw.clone();
        raw.left_neighbor = neighbour(&by_right, &d.left, i);
        raw.right_neighbor = neighbour(&by_left, &d.right, i);
        raw.successors = std::mem::take(&mut successors[i]);
        raw.predecessors = std::mem::take(&mut predecessors[i]);
        lanes.push(raw);
    }
    summary.lanes = lanes.len();
    summary.controlled_lanes = lanes.iter().filter(|l| l.has_traffic_control).count();
    summary.features = features.len();
    let map = LaneMap::new(name, lanes)
        .map_err(|e| SceneError::in_file(path, ErrorKind::Invalid(e.to_string())))?
        .with_features(features);
    Ok(LaneletMap { map, summary })
}

/// Whether two lane ids are the two directions of one lanelet.
fn same_lanelet(a: i64, b: i64) -> bool {
    (a - b).abs() == REVERSED_ID_OFFSET
}

/// Turns the right bound to run with the left one (by their end points), then
/// both if the left bound lies right of the direction of travel. Returns whether
/// anything was turned.
fn orient(left: &mut Bound, right: &mut Bound) -> bool {
    let d = |a: Point2, b: Point2| a.distance(b);
    let (l0, l1) = (left.points[0], left.points[left.points.len() - 1]);
    let (r0, r1) = (right.points[0], right.points[right.points.len() - 1]);
    let mut turned = false;
    if d(l0, r1) + d(l1, r0) < d(l0, r0) + d(l1, r1) {
        right.reverse();
        turned = true;
    }
    // Side test along the way: left of travel means a positive cross product of
    // the local direction and the right-to-left offset.
    let n = left.points.len().max(right.points.len()).max(2);
    let (l, r) = (resample(&left.points, n), resample(&right.points, n));
    let side: f64 = (0..n - 1)
        .map(|k| {
            let (c0x, c0y) = (0.5 * (l[k].x + r[k].x), 0.5 * (l[k].y + r[k].y));
            let (c1x, c1y) = (
                0.5 * (l[k + 1].x + r[k + 1].x),
                0.5 * (l[k + 1].y + r[k + 1].y),
            );
            let (dx, dy) = (c1x - c0x, c1y - c0y);
            dx * (l[k].y - r[k].y) - dy * (l[k].x - r[k].x)
        })
        .sum();
    if side < 0.0 {
        left.reverse();
        right.reverse();
        turned = true;
    }
    turned
}

fn resample(points: &[Point2], n: usize) -> Vec<Point2> {
    crate::geom::resample_by_arc_length(points, n)
}
