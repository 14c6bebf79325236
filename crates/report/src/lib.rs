//! Figures, drawn with plotters into PNG files, each with a title, labelled axes
//! and a legend. Text uses DejaVu Sans embedded in the binary (the `dejavu`
//! crate), so no system font is needed. Colours are Okabe–Ito where series must
//! be told apart.

mod bars;
mod chart;
mod contours;
mod domains;
pub mod html;
mod predictions;
mod selection;
pub mod tables;

pub use bars::{FRAME_COLOURS, frame_colour, plot_domain_bars};
pub use chart::{LANE_COLOUR, TRUTH_COLOUR};
pub use contours::plot_error_contours;
pub use domains::{DOMAIN_COLOURS, DomainLabels, plot_domains, plot_overlap};
pub use predictions::{
    HISTORY_COLOUR, VARIANT_A_COLOUR, VARIANT_B_COLOUR, Variant, plot_predictions,
};
pub use selection::{
    CANDIDATE_COLOUR, FUTURE_COLOUR, OBSERVED_COLOUR, PROJECTION_COLOUR, SELECTED_COLOUR,
    SELECTION_LISTED, SelectionFigure, candidates_phrase, plot_selection,
};

/// Why a figure could not be drawn.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// The scenario has no lane map.
    #[error("scenario {0} has no lane map")]
    NoMap(String),
    /// The focal track lacks an observed position.
    #[error("scenario {0}: the focal track is missing at an observed step")]
    FocalIncomplete(String),
    /// No candidate reference path was found.
    #[error("scenario {0}: no candidate reference path near the focal agent")]
    NoCandidates(String),
    /// Drawing or encoding failed.
    #[error("cannot draw {path}: {message}")]
    Draw {
        /// The output file.
        path: String,
        /// What failed.
        message: String,
    },
}
