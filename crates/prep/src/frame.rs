//! The frames a sample can be expressed in ([`Frame`]), and what defines each
//! lane-aligned one: how its candidate reference paths are ranked ([`Ranking`])
//! and how points are projected onto the chosen path ([`Projection`]).

use serde::{Deserialize, Serialize};

/// Most lane candidates a [`Frame::FrenetRoutes`] sample keeps as routes.
pub const MAX_ROUTE_PATHS: usize = 6;
/// Lane candidates a [`Frame::FrenetRoutes`] sample keeps when the config does
/// not say ([`crate::NormalizerConfig::route_paths`]): real intersections have
/// 3.0 candidates per scene, roundabouts 4.1.
pub const DEFAULT_ROUTE_PATHS: usize = 4;

/// Which frame samples are expressed in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum Frame {
    /// Agent-centric Cartesian.
    Cartesian,
    /// Frenét+ along the selected reference path.
    Frenet,
    /// The original Argoverse "+map" frame: (t, n) by plain orthogonal projection
    /// onto heuristic candidate centerlines ranked by how many observed points fall
    /// inside the lane polygons (observed steps only).
    #[cfg_attr(
        feature = "clap",
        value(help = "The original Argoverse \"+map\" (t, n) frame on heuristic centerlines")
    )]
    ArgoNt,
    /// Frenét+ that commits only as far as the observed history decides: when
    /// the best candidates tie on S1 + S2 (within [`crate::select::TIE_RELATIVE`]),
    /// the reference path is the lanes they share (then its straight
    /// extension), not whichever tied path the candidate order puts first. Not
    /// one of the paper's frames (a variant, see [`Frame::VARIANTS`]).
    #[cfg_attr(
        feature = "clap",
        value(
            help = "Frenét+ that, when the best paths tie on S1 + S2, follows only the lanes they share (a variant)"
        )
    )]
    FrenetShared,
    /// Frenét+ that keeps the route open: the sample is the Frenét+ sample
    /// (along the best path) holding the top [`crate::NormalizerConfig::route_paths`]
    /// candidate paths and, last, the agent-centric straight path along the
    /// focal heading (the Cartesian candidate); [`crate::routes`] expresses the
    /// scene along each of them and learns which one the future follows. Not one
    /// of the paper's frames (a variant, see [`Frame::VARIANTS`]).
    #[cfg_attr(
        feature = "clap",
        value(
            help = "Frenét+ over the top candidate paths and the Cartesian one, with a learned route choice (a variant)"
        )
    )]
    FrenetRoutes,
}

/// How a lane-aligned frame ranks its candidate reference paths.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Ranking {
    /// Frenét+: S1 + S2 on the observed positions ([`crate::select::rank`]).
    S1S2,
    /// argoverse-api: observed points inside the lane polygons
    /// ([`crate::select::rank_in_lane_polygons`]).
    LanePolygons,
    /// S1 + S2; on a tie the reference path is the tied paths' shared lanes
    /// ([`Frame::FrenetShared`]).
    S1S2Shared,
}

impl Frame {
    /// The paper's frames, in table order (the demo trains every model in each).
    pub const ALL: [Frame; 3] = [Frame::Cartesian, Frame::Frenet, Frame::ArgoNt];
    /// Frames beyond the paper, run on request (`experiment --frames`).
    pub const VARIANTS: [Frame; 2] = [Frame::FrenetShared, Frame::FrenetRoutes];

    /// Its name in configs and on the command line.
    pub fn as_str(self) -> &'static str {
        match self {
            Frame::Cartesian => "cartesian",
            Frame::Frenet => "frenet",
            Frame::ArgoNt => "argo-nt",
            Frame::FrenetShared => "frenet-shared",
            Frame::FrenetRoutes => "frenet-routes",
        }
    }

    /// The frame called `name` ([`Frame::as_str`]).
    pub fn from_name(name: &str) -> Option<Frame> {
        Frame::ALL
            .into_iter()
            .chain(Frame::VARIANTS)
            .find(|f| f.as_str() == name)
    }

    /// The definition of a frame, in one place: how its reference paths are ranked
    /// and how points are projected onto them; `None` for the agent-centric
    /// Cartesian frame, which has no reference path.
    pub fn reference(self) -> Option<(Ranking, Projection)> {
        match self {
            Frame::Cartesian => None,
            Frame::Frenet => Some((Ranking::S1S2, Projection::Interpolated)),
            Frame::ArgoNt => Some((Ranking::LanePolygons, Projection::Orthogonal)),
            Frame::FrenetShared => Some((Ranking::S1S2Shared, Projection::Interpolated)),
            Frame::FrenetRoutes => Some((Ranking::S1S2, Projection::Interpolated)),
        }
    }
}

/// How points are mapped onto a reference path.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Projection {
    /// `ReferencePath::to_frenet` / `to_city`: exact both ways.
    #[default]
    Interpolated,
    /// `ReferencePath::orthogonal_projection` / `orthogonal_to_city`: the
    /// classic nearest-point projection, not invertible in the wedges.
    Orthogonal,
}
